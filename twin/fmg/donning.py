"""Donning as physics: the causes of a session's fit, declared as one spec of distributions.

Putting the harness and band on moves and loads the buttons through a few physical causes,
each a named distribution of :data:`DONNING_SPEC` with its unit, its physical range (draws
are truncated there) and its source (the way dm_control's composer declares a variation):
the harness shifts and turns on the back, the strap slides along the shoulder and is
tightened more or less, the band turns, slides and is tightened, and each button seats a
little deeper or shallower in its holder and lands a little off its spot within the holder's
clearance. Skin and sensors warm up during the session. The buttons are mounted on the
harness and the band, so they move together: the only independent per-button scatter is what
the seating allows (a fraction of a millimetre).

The wearer's anthropometrics (:class:`twin.body.profile.UserProfile`) change the fit
deterministically: a larger chest (CC) or upper arm (UAC) than the device was sized for
stretches its elastic more (higher preload), a wider shoulder (SW) places the harness more
medially relative to the scapula.

A drawn donning is a flat dict of values (:meth:`Donning.record`, stored in every session's
metadata); :func:`realise` rebuilds the same :class:`Donning` from it
(``twin fmg simulate --donning FILE.json``).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin import seeds
from twin.body.profile import PAPER_PROFILES, UserProfile
from twin.errors import InputFormatError
from twin.fmg.layout import FsrLayout

#: The harness and band were fitted to the paper's training participant.
REFERENCE_PROFILE = PAPER_PROFILES["train"]


@dataclass(frozen=True)
class Variation:
    """One physical cause of donning variation: a truncated distribution.

    Attributes:
        name: key in a donning record.
        dist: ``normal`` (loc = mean, scale = sd), ``lognormal`` (of the log: loc, scale)
            or ``uniform`` (loc = low, scale = high).
        loc, scale: the distribution's parameters (units of ``unit``, log units for lognormal).
        low, high: physical range; a draw outside is redrawn (truncation).
        unit: unit of the value.
        per_button: one value per button (else one per session).
        source: where the magnitude comes from.
    """

    name: str
    dist: str
    loc: float
    scale: float
    low: float
    high: float
    unit: str
    per_button: bool
    source: str

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` draws within [low, high] (redrawn until inside; the ranges hold > 95 %)."""
        out = np.empty(n)
        todo = np.arange(n)
        while len(todo):
            if self.dist == "normal":
                x = rng.normal(self.loc, self.scale, len(todo))
            elif self.dist == "lognormal":
                x = np.exp(rng.normal(self.loc, self.scale, len(todo)))
            else:
                x = rng.uniform(self.loc, self.scale, len(todo))
            out[todo] = x
            todo = todo[(x < self.low) | (x > self.high)]
        return out

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


_MM = 1e-3
#: The donning spec. Order is the draw order (changing it changes every drawn donning).
DONNING_SPEC: tuple[Variation, ...] = (
    Variation(
        "harness_shift_u_m",
        "normal",
        0.0,
        8 * _MM,
        -20 * _MM,
        20 * _MM,
        "m",
        False,
        "re-donning a strapped harness by its shoulder straps and the spine: +-1-2 cm "
        "(same order as the 1 cm electrode shifts of armband re-donning, Hargrove et al. "
        "2008, IEEE TNSRE 16:49; Young et al. 2011, J Neural Eng 8:016001); engineering estimate",
    ),
    Variation(
        "harness_shift_v_m",
        "normal",
        0.0,
        8 * _MM,
        -20 * _MM,
        20 * _MM,
        "m",
        False,
        "as harness_shift_u_m, the other tangent direction of the back",
    ),
    Variation(
        "harness_rotation_rad",
        "normal",
        0.0,
        np.radians(3.0),
        -np.radians(8.0),
        np.radians(8.0),
        "rad",
        False,
        "harness turned about the back's normal; aligned on the spine by eye: a few degrees",
    ),
    Variation(
        "harness_tension",
        "lognormal",
        0.0,
        0.15,
        0.7,
        1.4,
        "x nominal",
        False,
        "strap tension set by hand: +-15 % (repeat tightening of elastic straps to a felt "
        "snugness; cf. 10-20 % repeatability of self-applied compression, Partsch et al. 2006)",
    ),
    Variation(
        "strap_slide_m",
        "normal",
        0.0,
        8 * _MM,
        -20 * _MM,
        20 * _MM,
        "m",
        False,
        "strap slides along the shoulder until it lies in the neck-acromion groove: +-1-2 cm",
    ),
    Variation(
        "band_rotation_rad",
        "normal",
        0.0,
        np.radians(8.0),
        -np.radians(20.0),
        np.radians(20.0),
        "rad",
        False,
        "band turned about the upper arm: the triceps is found by touch, +-10-20 degrees "
        "(armband rotation in myoelectric re-donning studies, e.g. Hargrove et al. 2008)",
    ),
    Variation(
        "band_slide_m",
        "normal",
        0.0,
        8 * _MM,
        -25 * _MM,
        25 * _MM,
        "m",
        False,
        "band slid along the humerus: placed mid-arm by eye, +-1-2.5 cm",
    ),
    Variation(
        "band_tension",
        "lognormal",
        0.0,
        0.15,
        0.7,
        1.4,
        "x nominal",
        False,
        "band tightened by hand (hook-and-loop): +-15 %, as harness_tension",
    ),
    Variation(
        "button_seat_depth_m",
        "normal",
        0.0,
        0.3 * _MM,
        -0.8 * _MM,
        0.8 * _MM,
        "m",
        True,
        "how deep each spherical button seats against the skin through its holder: the "
        "holder's axial play, +-0.3 mm (printed holder tolerance; assumption)",
    ),
    Variation(
        "button_offset_u_m",
        "normal",
        0.0,
        0.5 * _MM,
        -1.5 * _MM,
        1.5 * _MM,
        "m",
        True,
        "button off its spot within the holder's lateral clearance (0.5 mm; assumption)",
    ),
    Variation(
        "button_offset_v_m",
        "normal",
        0.0,
        0.5 * _MM,
        -1.5 * _MM,
        1.5 * _MM,
        "m",
        True,
        "as button_offset_u_m, the other tangent direction",
    ),
    Variation(
        "skin_warmup_fraction",
        "uniform",
        0.03,
        0.12,
        0.03,
        0.12,
        "1",
        False,
        "preload relaxation as skin and fabric creep under the straps: 3-12 % (soft-tissue "
        "stress relaxation under sustained load, Zheng & Mak 1999, IEEE TRE 7:257)",
    ),
    Variation(
        "skin_warmup_tau_s",
        "uniform",
        120.0,
        600.0,
        120.0,
        600.0,
        "s",
        False,
        "time constant of that relaxation: minutes (Zheng & Mak 1999)",
    ),
    Variation(
        "sensor_temp_rise_c",
        "uniform",
        3.0,
        7.0,
        3.0,
        7.0,
        "C",
        False,
        "sensors warm from room (~25 C) towards skin temperature (~32 C)",
    ),
    Variation(
        "sensor_temp_tau_s",
        "uniform",
        60.0,
        300.0,
        60.0,
        300.0,
        "s",
        False,
        "thermal time constant of a button on skin under fabric: minutes (assumption)",
    ),
)
_SPEC_BY_NAME = {v.name: v for v in DONNING_SPEC}

#: Nominal button preload at the reference profile and nominal tension (N).
PRELOAD_N = {"harness_back": 1.0, "shoulder_strap": 1.0, "arm_band": 1.0}
#: Preload change per relative change of the circumference under a fixed-size elastic strap.
CIRCUMFERENCE_PRELOAD_GAIN = 4.0
#: Fraction of the extra shoulder half-width by which the harness sits more medially.
SW_PLACEMENT_FRACTION = 0.5
#: Which tension loads which section (one harness: the strap tightens the back panel too).
SECTION_TENSION = {
    "harness_back": "harness_tension",
    "shoulder_strap": "harness_tension",
    "arm_band": "band_tension",
}


def spec_dict() -> list[dict]:
    """The spec as JSON-able data (what ``twin fmg report`` prints)."""
    return [v.to_dict() for v in DONNING_SPEC]


def spec_digest() -> str:
    """SHA-256 (16 hex) of the spec and the deterministic fit constants: a donning model id."""
    blob = json.dumps(
        {
            "spec": spec_dict(),
            "preload": PRELOAD_N,
            "circumference_gain": CIRCUMFERENCE_PRELOAD_GAIN,
            "sw_fraction": SW_PLACEMENT_FRACTION,
        },
        sort_keys=True,
        default=float,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Donning:
    """One session's fit of the device.

    Attributes:
        seed: the seed it was drawn from; session: the session number mixed into it.
        pos_local: donned button centres (m), (N_FSR, 3), carrier frames.
        normal_local: donned inward normals, (N_FSR, 3), carrier frames.
        preload_n: button preload from strap tension and fit right after donning (N), (N_FSR,).
        seat_depth_m: how much deeper each button seats than nominal (m), (N_FSR,).
        warmup_fraction, warmup_tau_s: preload relaxation over the session.
        temp_rise_c, temp_tau_s: sensor warm-up from room to skin temperature.
        values: the drawn values of :data:`DONNING_SPEC` (lists for per-button ones).
        profile: the wearer.
    """

    seed: int | None
    session: int
    pos_local: np.ndarray
    normal_local: np.ndarray
    preload_n: np.ndarray
    seat_depth_m: np.ndarray
    warmup_fraction: float
    warmup_tau_s: float
    temp_rise_c: float
    temp_tau_s: float
    values: dict
    profile: UserProfile

    def preload_at(self, t_s: np.ndarray) -> np.ndarray:
        """Button preload (T, N_FSR) at session times ``t_s`` (skin warm-up relaxation)."""
        relax = 1.0 - self.warmup_fraction * (1.0 - np.exp(-np.asarray(t_s) / self.warmup_tau_s))
        return relax[:, None] * self.preload_n[None, :]

    def temperature_rise_at(self, t_s: np.ndarray) -> np.ndarray:
        """Sensor temperature above room temperature (C), (T,)."""
        return self.temp_rise_c * (1.0 - np.exp(-np.asarray(t_s) / self.temp_tau_s))

    def record(self) -> dict:
        """JSON-able record: seed, session, spec digest, profile and every drawn value."""
        return {
            "seed": self.seed,
            "session": self.session,
            "spec_digest": spec_digest(),
            "profile": self.profile.to_dict(),
            "values": self.values,
        }


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of vectors v (..., 3) about a unit axis."""
    c, s = np.cos(angle), np.sin(angle)
    return v * c + np.cross(axis, v) * s + np.outer(v @ axis, axis) * (1 - c)


def _tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, ref)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def draw_values(seed: int, session: int, n_buttons: int) -> dict:
    """Draw every variation of :data:`DONNING_SPEC` for one session (JSON-able values)."""
    rng = seeds.stream(seed, "donning", session)
    values: dict = {}
    for v in DONNING_SPEC:
        x = v.draw(rng, n_buttons if v.per_button else 1)
        values[v.name] = x.tolist() if v.per_button else float(x[0])
    return values


def check_values(values: object, n_buttons: int, where: str) -> dict:
    """``values`` checked against the spec: every name, the right length, in range.

    Raises:
        InputFormatError: a missing, unknown, mis-sized, non-finite or out-of-range value.
    """
    if not isinstance(values, dict):
        raise InputFormatError(f"{where}: donning values must be an object, got {values!r:.60}")
    unknown = sorted(set(values) - set(_SPEC_BY_NAME))
    missing = [n for n in _SPEC_BY_NAME if n not in values]
    if unknown or missing:
        raise InputFormatError(f"{where}: donning values: missing {missing}, unknown {unknown}")
    out: dict = {}
    for name, v in _SPEC_BY_NAME.items():
        try:
            x = np.asarray(values[name], dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputFormatError(f"{where}: donning value {name!r} is not numeric") from exc
        want = (n_buttons,) if v.per_button else ()
        if x.shape != want:
            raise InputFormatError(
                f"{where}: donning value {name!r} has shape {x.shape}, expected {want}"
            )
        if not np.isfinite(x).all() or (x < v.low - 1e-12).any() or (x > v.high + 1e-12).any():
            raise InputFormatError(
                f"{where}: donning value {name!r} = {x.tolist()} outside its physical range "
                f"[{v.low:g}, {v.high:g}] {v.unit}"
            )
        out[name] = x.tolist() if v.per_button else float(x)
    return out


def realise(
    layout: FsrLayout,
    values: dict,
    humerus_axis_local: np.ndarray,
    lateral_local: np.ndarray,
    profile: UserProfile = REFERENCE_PROFILE,
    seed: int | None = None,
    session: int = 0,
    where: str = "donning",
) -> Donning:
    """The :class:`Donning` that a set of drawn values gives on ``layout`` for ``profile``.

    Args:
        layout: the nominal sites.
        values: one value per variation of :data:`DONNING_SPEC` (checked).
        humerus_axis_local: unit shoulder->elbow axis in the humerus frame (band rotation).
        lateral_local: unit vector towards the wearer's right, in the torso frame (SW shift).
        profile: the wearer.
        seed, session: where the values came from (recorded; the session keys the noise).
        where: what the values came from, for error messages (a file name).
    """
    n = len(layout.names)
    val = check_values(values, n, where)
    pos = layout.pos_local.copy()
    nrm = layout.normal_local.copy()
    ref = REFERENCE_PROFILE

    # Harness back: rigid shift + rotation about the mean normal, placement from SW.
    idx = layout.indices("harness_back")
    n_mean = nrm[idx].mean(axis=0)
    n_mean /= np.linalg.norm(n_mean)
    u, v = _tangent_basis(n_mean)
    rot = val["harness_rotation_rad"]
    sw_shift = (
        -SW_PLACEMENT_FRACTION * 0.5 * (profile.shoulder_width_cm - ref.shoulder_width_cm) / 100.0
    )
    centre = pos[idx].mean(axis=0)
    moved = (
        centre
        + _rotate(pos[idx] - centre, n_mean, rot)
        + val["harness_shift_u_m"] * u
        + val["harness_shift_v_m"] * v
    )
    pos[idx] = moved + sw_shift * lateral_local
    nrm[idx] = _rotate(nrm[idx], n_mean, rot)

    # Strap: slides along itself (the arc's tangent is normal x column direction).
    idx = layout.indices("shoulder_strap")
    tangents = np.cross(nrm[idx], lateral_local)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    pos[idx] += val["strap_slide_m"] * tangents

    # Band: turns about and slides along the humerus axis.
    idx = layout.indices("arm_band")
    turn = val["band_rotation_rad"]
    pos[idx] = (
        _rotate(pos[idx], humerus_axis_local, turn) + val["band_slide_m"] * humerus_axis_local
    )
    nrm[idx] = _rotate(nrm[idx], humerus_axis_local, turn)

    # Every button: within its holder's clearance.
    off_u, off_v = np.asarray(val["button_offset_u_m"]), np.asarray(val["button_offset_v_m"])
    for i in range(n):
        a, b = _tangent_basis(nrm[i])
        pos[i] += off_u[i] * a + off_v[i] * b

    # Preloads: the section's strap tension x how much the wearer's circumference stretches it.
    circ = {
        "harness_back": profile.chest_circumference_cm / ref.chest_circumference_cm - 1.0,
        "shoulder_strap": profile.chest_circumference_cm / ref.chest_circumference_cm - 1.0,
        "arm_band": profile.upper_arm_circumference_cm / ref.upper_arm_circumference_cm - 1.0,
    }
    preload = np.array(
        [
            PRELOAD_N[s]
            * val[SECTION_TENSION[s]]
            * max(0.1, 1.0 + CIRCUMFERENCE_PRELOAD_GAIN * circ[s])
            for s in layout.section
        ]
    )
    return Donning(
        seed=None if seed is None else int(seed),
        session=int(session),
        pos_local=pos,
        normal_local=nrm / np.linalg.norm(nrm, axis=1, keepdims=True),
        preload_n=preload,
        seat_depth_m=np.asarray(val["button_seat_depth_m"]),
        warmup_fraction=val["skin_warmup_fraction"],
        warmup_tau_s=val["skin_warmup_tau_s"],
        temp_rise_c=val["sensor_temp_rise_c"],
        temp_tau_s=val["sensor_temp_tau_s"],
        values=val,
        profile=profile,
    )


def don(
    layout: FsrLayout,
    seed: int,
    session: int,
    humerus_axis_local: np.ndarray,
    lateral_local: np.ndarray,
    profile: UserProfile = REFERENCE_PROFILE,
) -> Donning:
    """Draw one session's donning from :data:`DONNING_SPEC` and realise it.

    Args:
        layout: the nominal sites.
        seed: base seed of the experiment.
        session: session number (mixed with ``seed``; each session re-dons).
        humerus_axis_local: unit shoulder->elbow axis in the humerus frame (band rotation).
        lateral_local: unit vector towards the wearer's right, in the torso frame (SW shift).
        profile: the wearer.
    """
    values = draw_values(seed, session, len(layout.names))
    return realise(
        layout, values, humerus_axis_local, lateral_local, profile, seed=seed, session=session
    )


def load_donning_values(path: Path) -> tuple[dict, int]:
    """The drawn values (and session) of a donning record file.

    Accepts a :meth:`Donning.record` JSON, or the ``meta`` of a ``twin fmg simulate`` run
    (an object with a ``donning`` record).

    Raises:
        InputFormatError: unreadable JSON, no ``values``, or values the spec refuses.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputFormatError(f"{path}: cannot read a donning record (JSON): {exc}") from exc
    if isinstance(doc, dict) and "donning" in doc and "values" not in doc:
        doc = doc["donning"]
    if not isinstance(doc, dict) or "values" not in doc:
        raise InputFormatError(f"{path}: a donning record needs a 'values' object")
    digest = doc.get("spec_digest")
    if digest is not None and digest != spec_digest():
        raise InputFormatError(
            f"{path}: field 'spec_digest' {digest!r} is from another donning model "
            f"(this one is {spec_digest()!r})"
        )
    session = doc.get("session", 0)
    if isinstance(session, bool) or not isinstance(session, int) or session < 0:
        raise InputFormatError(f"{path}: field 'session' must be a non-negative integer")
    return doc["values"], session
