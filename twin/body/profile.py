"""User profiles: the body measures that size MyoArm (retargeting) and the FMG harness fit.

The paper's transfer table (Table "Accuracy of model transfer to new users") lists chest
circumference (CC), shoulder width (SW) and upper-arm circumference (UAC); its header says
mm but the values (98/44/28 ...) are centimetres, as stored here.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

#: Segment length per unit of body height (Drillis & Contini 1966, as tabulated by Winter,
#: "Biomechanics and Motor Control of Human Movement"): shoulder-elbow 0.186 H,
#: elbow-wrist 0.146 H.
UPPER_ARM_PER_HEIGHT = 0.186
FOREARM_PER_HEIGHT = 0.146


@dataclass(frozen=True)
class UserProfile:
    """One person's measures.

    Attributes:
        name: label (``"train"``, ``"user1"``, ...).
        chest_circumference_cm: CC.
        shoulder_width_cm: SW.
        upper_arm_circumference_cm: UAC.
        height_m: body height; gives segment lengths when those are not measured.
        upper_arm_length_m: measured shoulder-to-elbow length (joint centres), if known.
        forearm_length_m: measured elbow-to-wrist length (joint centres), if known.
    """

    name: str
    chest_circumference_cm: float
    shoulder_width_cm: float
    upper_arm_circumference_cm: float
    height_m: float | None = None
    upper_arm_length_m: float | None = None
    forearm_length_m: float | None = None

    def __post_init__(self) -> None:
        for field_name, lo, hi in (
            ("chest_circumference_cm", 50.0, 160.0),
            ("shoulder_width_cm", 25.0, 70.0),
            ("upper_arm_circumference_cm", 15.0, 60.0),
        ):
            v = getattr(self, field_name)
            if not lo <= v <= hi:
                raise ValueError(
                    f"{self.name}: {field_name}={v} outside {lo}-{hi} cm (given in mm?)"
                )
        if self.height_m is not None and not 1.0 <= self.height_m <= 2.3:
            raise ValueError(f"{self.name}: height_m={self.height_m} outside 1.0-2.3 m")

    @property
    def upper_arm_m(self) -> float | None:
        """Shoulder-to-elbow length (m): measured, else from height, else None."""
        if self.upper_arm_length_m is not None:
            return self.upper_arm_length_m
        return UPPER_ARM_PER_HEIGHT * self.height_m if self.height_m else None

    @property
    def forearm_m(self) -> float | None:
        """Elbow-to-wrist length (m): measured, else from height, else None."""
        if self.forearm_length_m is not None:
            return self.forearm_length_m
        return FOREARM_PER_HEIGHT * self.height_m if self.height_m else None

    def to_dict(self) -> dict:
        return asdict(self)

    def arm_area_ratio(self, reference: UserProfile) -> float:
        """Cross-section of this person's upper arm over ``reference``'s: (UAC / UAC_ref)^2.

        The arm's muscle area follows from its circumference and the fat around it
        (AMA = (UAC - pi TSF)^2 / 4 pi, Heymsfield et al. 1982, Am J Clin Nutr 36:680);
        with no skinfold measured, the arm is taken to have the reference's composition
        (skinfold in proportion to circumference), so muscle, fat and the whole
        cross-section all scale by this ratio.
        """
        return (self.upper_arm_circumference_cm / reference.upper_arm_circumference_cm) ** 2


#: The paper's training participant and the three transfer users (CC/SW/UAC in cm).
PAPER_PROFILES: dict[str, UserProfile] = {
    p.name: p
    for p in (
        UserProfile("train", 98.0, 44.0, 28.0),
        UserProfile("user1", 99.0, 46.0, 30.5),
        UserProfile("user2", 92.0, 44.0, 25.5),
        UserProfile("user3", 96.0, 50.0, 34.5),
    )
}
