"""SimulatedFsrDevice: an ArmMotion, a session and a wearer in; FsrFrames (and labels) out.

The signal path is body state -> muscle state -> button forces -> counts
(:meth:`SimulatedFsrDevice.counts`): it receives joint trajectories turned into MuJoCo body
states (qpos/qvel/qacc, tendon lengths and moment arms, inverse-dynamics torques) and never
the labels. :meth:`SimulatedFsrDevice.record` adds the labels, computed separately by
:func:`twin.fmg.labels.arm_labels`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twin import seeds
from twin.body.kinematics import ArmKinematics
from twin.body.motion import ArmMotion
from twin.body.profile import UserProfile
from twin.fmg.body import MyoArmBody
from twin.fmg.donning import REFERENCE_PROFILE, Donning, don, realise
from twin.fmg.fsr import FsrArray
from twin.fmg.labels import arm_labels
from twin.fmg.layout import FsrLayout, load_layout
from twin.fmg.muscles import MuscleModel
from twin.fmg.tissue import TissueModel
from twin.frames import SAMPLE_RATE_HZ, FsrFrames

#: The device model's version: changes whenever the physics change what a session reads
#: (dataset builds key their resumption on it). 2: issue 14 (donning spec, excursion-scaled
#: hysteresis, recomputed length ranges, bone occlusion, compartments, girdle-driven
#: trapezius, plane-dependent rhythm). 3: issue 14 (glenohumeral stability in the force
#: distribution, the band lagging humeral rotation, skin dragged by every nearby bone). 4:
#: issue 14 (holder tension: the band's loop and the strap's columns press their buttons
#: harder when the body under them stretches them).
DEVICE_MODEL = "fmg-4"
#: Frames per pass through the batched muscle and tissue stages (bounds memory).
CHUNK_FRAMES = 1024


@dataclass
class FmgRecording:
    """One simulated session.

    Attributes:
        frames: the device's output stream.
        force_n: button forces before transduction (N), (T, 32).
        labels: ``elbow_rel_shoulder_m`` and ``wrist_rel_shoulder_m`` (T, 3).
        donning: the session's fit.
        seed: noise seed used (with the session number).
    """

    frames: FsrFrames
    force_n: np.ndarray
    labels: dict[str, np.ndarray]
    donning: Donning
    seed: int


class SimulatedFsrDevice:
    """The FMG device worn by a simulated MyoArm.

    Args:
        profile: the wearer (fit of harness and band; muscle strength from the arm's girth).
        device_seed: the physical device (part-to-part sensor gains).
        layout: the nominal sites (the device MJCF when omitted).
        body: the wearer's MyoArm (e.g. scaled to the person); myo-sim's default when omitted.
    """

    def __init__(
        self,
        profile: UserProfile = REFERENCE_PROFILE,
        device_seed: int = 0,
        layout: FsrLayout | None = None,
        body: MyoArmBody | None = None,
    ) -> None:
        self.profile = profile
        self.layout = layout if layout is not None else load_layout()
        self.body = body if body is not None else MyoArmBody()
        # A thicker arm has the larger muscles (same composition as the reference's).
        self.muscles = MuscleModel(self.body, profile.arm_area_ratio(REFERENCE_PROFILE))
        self.sensors = FsrArray.from_seed(device_seed, len(self.layout.names))
        # Labels only, never the signal path: its own model compiled from the same spec.
        self.kinematics = ArmKinematics(self.body.spec)
        m = self.body.model
        rest = self.body.state(self.body.rest_motion())
        rot = rest.xmat[0]
        hum, ulna, torso = (m.body(n).id for n in ("humerus_r", "ulna_r", "torso"))
        axis = rest.xpos[0, ulna] - rest.xpos[0, hum]
        self._humerus_axis_local = rot[hum].T @ (axis / np.linalg.norm(axis))
        # MyoArm's world: the person's right is -X.
        self._lateral_local = rot[torso].T @ np.array([-1.0, 0.0, 0.0])

    def don(self, seed: int, session: int = 0) -> Donning:
        """This session's fit of the device on the wearer."""
        return don(
            self.layout, seed, session, self._humerus_axis_local, self._lateral_local, self.profile
        )

    def replay_donning(
        self, values: dict, session: int = 0, seed: int | None = None, where: str = "donning"
    ) -> Donning:
        """A recorded donning (its drawn values) on this wearer, e.g. from ``--donning FILE``."""
        return realise(
            self.layout,
            values,
            self._humerus_axis_local,
            self._lateral_local,
            self.profile,
            seed=seed,
            session=session,
            where=where,
        )

    def forces_n(self, motion: ArmMotion, donning: Donning) -> np.ndarray:
        """Button forces (N), (T, 32), from the simulated body (muscles, tissue, strap)."""
        tissue = TissueModel(self.body, self.muscles, self.layout, donning)
        out = np.empty((len(motion), len(self.layout.names)))
        for start in range(0, len(motion), CHUNK_FRAMES):
            stop = min(start + CHUNK_FRAMES, len(motion))
            state = self.body.state(motion, start, stop)
            out[start:stop] = tissue.forces_n(state, self.muscles(state))
        return out

    def counts(
        self, motion: ArmMotion, donning: Donning, seed: int
    ) -> tuple[FsrFrames, np.ndarray]:
        """The device's frames for ``motion`` (and the button forces behind them).

        Args:
            motion: the arm's joint-space motion (session time starts at its first frame);
                one frame per motion sample (see :func:`at_device_rate`).
            donning: the session's fit.
            seed: noise seed (mixed with the donning's session number).
        """
        force = self.forces_n(motion, donning)
        t = motion.t_s - motion.t_s[0]
        rng = seeds.stream(seed, "sensor_noise", donning.session)
        counts = self.sensors.counts(force, t, donning.temperature_rise_at(t), rng)
        return FsrFrames.from_counts(motion.t_s, counts), force

    def record(
        self, motion: ArmMotion, session: int, seed: int, donning: Donning | None = None
    ) -> FmgRecording:
        """Simulate one session: re-don, read the sensors, and label from the kinematics.

        The motion is first resampled to the device's 100 Hz when it comes at another rate.

        Args:
            motion: the arm's motion.
            session: the session number (the donning and the noise stream).
            seed: the run's seed.
            donning: a given fit (a replayed one) instead of drawing the session's.
        """
        motion = at_device_rate(motion)
        donning = self.don(seed, session) if donning is None else donning
        frames, force = self.counts(motion, donning, seed)
        return FmgRecording(
            frames=frames,
            force_n=force,
            labels=arm_labels(motion, self.kinematics),
            donning=donning,
            seed=int(seed),
        )


def at_device_rate(motion: ArmMotion) -> ArmMotion:
    """``motion`` sampled at the device's 100 Hz (linear interpolation), itself if it already is."""
    dt = 1.0 / SAMPLE_RATE_HZ
    if len(motion) > 1 and np.allclose(np.diff(motion.t_s), dt, rtol=1e-3, atol=0.0):
        return motion
    t = motion.t_s[0] + np.arange(int(np.floor(motion.duration_s / dt + 1e-9)) + 1) * dt

    def interp(a: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t, motion.t_s, a[:, j]) for j in range(a.shape[1])], axis=1)

    return ArmMotion(
        t_s=t,
        arm_q_rad=interp(motion.arm_q_rad),
        co_contraction=np.interp(t, motion.t_s, motion.co_contraction),
        source={**motion.source, "resampled_to_hz": SAMPLE_RATE_HZ},
        girdle_offset_rad=None
        if motion.girdle_offset_rad is None
        else interp(motion.girdle_offset_rad),
    )
