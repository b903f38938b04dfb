"""The dataset builder's session generator: one simulated session of the FMG device.

``twin dataset build`` (twin/data/build.py) imports ``twin.data.generate:generate_session``
and calls it per (user, session): a new synthetic 'mixed' motion (the paper's protocol), a
new donning of the device on that user, counts and labels.
"""

from __future__ import annotations

import functools

from twin import seeds
from twin.body.profile import PAPER_PROFILES
from twin.data.session import SessionArrays
from twin.errors import DatasetError
from twin.fmg.device import DEVICE_MODEL, SimulatedFsrDevice
from twin.fmg.donning import spec_digest
from twin.mocap.synthetic import generate_session as generate_motion_session

MOTION_KIND = "mixed"


@functools.cache
def _device(user: str) -> SimulatedFsrDevice:
    # One device per user and process: building MyoArm takes seconds, a session far less.
    return SimulatedFsrDevice(profile=PAPER_PROFILES[user])


def generate_session(user: str, session_index: int, n_samples: int, seed: int) -> SessionArrays:
    """Simulate session ``session_index`` of ``user`` (``n_samples`` at 100 Hz).

    Args:
        user: a profile name of :data:`twin.body.profile.PAPER_PROFILES` (train, user1..3).
        session_index: the donning (the device is re-donned every session).
        n_samples: samples to produce.
        seed: the session's seed: motion, donning and noise derive from it.

    Raises:
        DatasetError: unknown user.
    """
    if user not in PAPER_PROFILES:
        raise DatasetError(f"unknown user {user!r}: choose from {sorted(PAPER_PROFILES)}")
    return simulate_session(_device(user), session_index, n_samples, seed, "twin.data.generate")


def session_resume_key() -> dict:
    """What a dataset session depends on besides (generator, seed, user, length): the device
    model's version and the donning spec (``twin dataset build`` rebuilds on a change)."""
    return {"device_model": DEVICE_MODEL, "donning_spec": spec_digest()}


generate_session.resume_key = session_resume_key  # type: ignore[attr-defined]


def simulate_session(
    device: SimulatedFsrDevice,
    session_index: int,
    n_samples: int,
    seed: int,
    generator: str,
    extra_meta: dict | None = None,
) -> SessionArrays:
    """One session of the paper's protocol on ``device``: a new 'mixed' motion, a new donning.

    Args:
        device: the wearer's simulated device (body, fit, sensors).
        session_index: the donning (the device is re-donned every session).
        n_samples: samples to produce.
        seed: the session's seed: motion, donning and noise derive from it.
        generator: recorded as the session's ``generator``.
        extra_meta: further entries of the session's metadata (before ``donning``).
    """
    motion_seed = seeds.derive(seed, "motion", session_index)
    motion = generate_motion_session(MOTION_KIND, n_samples, motion_seed, device.kinematics)
    rec = device.record(motion, session=session_index, seed=seed)
    return SessionArrays(
        t_s=rec.frames.t_s,
        counts=rec.frames.counts,
        elbow_rel_shoulder_m=rec.labels["elbow_rel_shoulder_m"],
        wrist_rel_shoulder_m=rec.labels["wrist_rel_shoulder_m"],
        meta={
            "generator": generator,
            "motion": motion.source,
            "motion_seed": motion_seed,
            "device_seed": int(device.sensors.device_seed),
            "resume_key": session_resume_key(),
            **(extra_meta or {}),
            "donning": rec.donning.record(),
        },
    )
