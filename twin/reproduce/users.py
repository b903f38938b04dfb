"""New users for the transfer experiment: MyoArm scaled to each person and the harness refitted.

The paper's user table gives chest circumference (CC), shoulder width (SW) and upper-arm
circumference (UAC) only. The twin turns them into a different body and a different fit:

- arm scaling: segment lengths follow stature (Drillis & Contini), and stature follows
  the shoulder (biacromial) width, 0.259 H in the same tables, so both arm segments of
  MyoArm are scaled by ``SW / SW_train`` about their proximal joints
  (:func:`twin.mocap.retarget.scale_myoarm_spec`). The muscles' length ranges are scaled by
  each muscle-tendon unit's length change at the reference pose, so the force-length
  curves follow the longer bones. The upper-arm band stays at the same fraction of the
  humerus (its sites move along the bone's axis).
- arm girth: a thicker arm (UAC) is taken to be the reference's arm in a larger
  cross-section, (UAC / UAC_train)^2 (same composition: the paper gives no skinfolds), so
  every muscle's F0, hence its thickness under the buttons, and the arm segments' mass
  scale with it (:meth:`twin.body.profile.UserProfile.arm_area_ratio`): the same motion
  takes a stronger arm less activation, and a heavier one more torque.
- girdle rhythm: people differ in how much of an arm elevation their scapula and clavicle
  take (a between-person sd of about 19 %, :data:`RHYTHM_GAIN_SD`), which the paper did not
  measure: each new user's gain is drawn once from that spread (:func:`rhythm_gain`) and
  scales MyoArm's girdle couplings; the arm's orientation on the thorax is unchanged, the
  shoulder and everything the harness and strap press on move by the user's share.
- harness fit: CC, SW and UAC drive the donning (:func:`twin.fmg.donning.don`): preloads
  of the harness and the band from the circumferences, the harness's lateral placement
  from SW.

The training participant (``train``) is MyoArm unscaled; ``user2`` has the same SW and is
therefore not lengthened, only thinner (UAC 25.5 against 28) and refitted (CC 92 against 98).
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from twin import seeds
from twin.body.myoarm import compile_quietly, myoarm_spec
from twin.body.profile import PAPER_PROFILES, UserProfile
from twin.data.generate import session_resume_key, simulate_session
from twin.data.session import SessionArrays
from twin.errors import DatasetError
from twin.fmg.body import MyoArmBody
from twin.fmg.device import SimulatedFsrDevice
from twin.fmg.layout import FsrLayout, load_layout
from twin.mocap.retarget import model_segment_lengths, scale_myoarm_spec

#: The bodies :func:`scaled_body` lengthens (upper arm, forearm) whose mass it scales.
SCALED_SEGMENTS = ("humerus_r", "ulna_r", "radius_r")
#: The girdle joints MyoArm couples to the elevation, and the phantoms that undo them for the
#: humerus (so that the arm's orientation on the thorax stays what the motion asks for).
GIRDLE_COUPLED = (
    "sternoclavicular_r2_r",
    "sternoclavicular_r3_r",
    "acromioclavicular_r1_r",
    "acromioclavicular_r2_r",
    "acromioclavicular_r3_r",
    "unrotscap_r2_r",
    "unrotscap_r3_r",
    "unrothum_r1_r",
    "unrothum_r2_r",
    "unrothum_r3_r",
)
#: Between-person spread of the girdle's share of arm elevation, as a fraction of the mean:
#: maximal scapular upward rotation 36.2 +/- 7.0 degrees over 42 healthy shoulders
#: (J Shoulder Elbow Surg 2010, 19:209, PMID 19995681), an sd of 19 %.
RHYTHM_GAIN_SD = 0.19
#: A drawn rhythm gain stays within 2 sd of the mean.
RHYTHM_GAIN_RANGE = (1.0 - 2 * RHYTHM_GAIN_SD, 1.0 + 2 * RHYTHM_GAIN_SD)
#: Seed of the draw of each new user's unmeasured traits (the rhythm gain); the paper's users
#: are fixed people, so it is one constant, recorded in every session's metadata.
USER_TRAITS_SEED = 0
#: The transfer users of the paper's user table.
TRANSFER_USERS = ("user1", "user2", "user3")
GENERATOR = "twin.reproduce.users:generate_session"
#: How the twin builds a new user (in each session's resume key): 1, segment lengths and
#: the fit; 2, also muscle strength and segment mass from the arm's girth, and the girdle's
#: rhythm drawn from the population's spread.
USER_MODEL = 2


def arm_scale(profile: UserProfile, reference: UserProfile = PAPER_PROFILES["train"]) -> float:
    """Segment-length factor of ``profile`` against the training participant (SW ratio)."""
    return profile.shoulder_width_cm / reference.shoulder_width_cm


def rhythm_gain(user: str) -> float:
    """The girdle's share of arm elevation in ``user`` over MyoArm's: 1 for the training
    participant (MyoArm's rhythm stands for them), drawn for a new user from the population's
    spread (:data:`RHYTHM_GAIN_SD`, seeded by :data:`USER_TRAITS_SEED` and the user's name),
    since the paper did not measure it.

    Raises:
        DatasetError: unknown user.
    """
    if user not in PAPER_PROFILES:
        raise DatasetError(f"unknown user {user!r}: choose from {sorted(PAPER_PROFILES)}")
    if user == "train":
        return 1.0
    rng = np.random.default_rng(seeds.derive(USER_TRAITS_SEED, "user_traits", seeds.name_key(user)))
    return float(np.clip(rng.normal(1.0, RHYTHM_GAIN_SD), *RHYTHM_GAIN_RANGE))


def scaled_body(factor: float, area_ratio: float = 1.0, rhythm: float = 1.0) -> MyoArmBody:
    """MyoArm scaled to a person.

    Args:
        factor: both arm segments' length over MyoArm's (muscle length ranges to match).
        area_ratio: the arm's cross-section over MyoArm's
            (:meth:`twin.body.profile.UserProfile.arm_area_ratio`): the segments' mass
            scales with their volume, ``factor`` x ``area_ratio``.
        rhythm: the girdle's share of elevation over MyoArm's (:func:`rhythm_gain`): every
            girdle coupling's slope, and its phantom's, times ``rhythm``.
    """
    base_spec = myoarm_spec()
    if all(abs(x - 1.0) < 1e-9 for x in (factor, area_ratio, rhythm)):
        return MyoArmBody(base_spec)
    base_model = compile_quietly(base_spec)
    lengths = model_segment_lengths(base_model)
    spec = scale_myoarm_spec(
        base_spec, upper_arm_m=factor * lengths["upper_arm"], forearm_m=factor * lengths["forearm"]
    )
    scaled_model = compile_quietly(spec)
    ratio = _rest_lengths(scaled_model) / _rest_lengths(base_model)
    for actuator, r in zip(spec.actuators, ratio, strict=True):
        actuator.lengthrange = np.asarray(actuator.lengthrange) * r
    for name in SCALED_SEGMENTS:
        b = spec.body(name)
        b.mass = b.mass * factor * area_ratio
        b.ipos = np.asarray(b.ipos) * factor
        # A long segment's inertia is dominated by its length (m L^2 / 12).
        b.inertia = np.asarray(b.inertia) * factor * area_ratio * factor**2
    for eq in spec.equalities:
        if eq.type == mujoco.mjtEq.mjEQ_JOINT and eq.name1 in GIRDLE_COUPLED:
            data = np.asarray(eq.data, dtype=float)
            data[1:5] *= rhythm  # the polynomial's terms in the elevation (a0 is the offset)
            eq.data = data
    return MyoArmBody(spec)


def _rest_lengths(model: mujoco.MjModel) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_tendon(model, data)
    mujoco.mj_transmission(model, data)
    return data.actuator_length.copy()


def scaled_layout(body: MyoArmBody, factor: float, layout: FsrLayout | None = None) -> FsrLayout:
    """The device's sites on a body scaled by ``factor``: band sites slid along the humerus."""
    layout = layout if layout is not None else load_layout()
    m, d = body.model, mujoco.MjData(body.model)
    mujoco.mj_kinematics(m, d)
    hum, ulna = m.body("humerus_r").id, m.body("ulna_r").id
    axis_world = d.xpos[ulna] - d.xpos[hum]
    axis = d.xmat[hum].reshape(3, 3).T @ (axis_world / np.linalg.norm(axis_world))
    pos = layout.pos_local.copy()
    band = layout.indices("arm_band")
    along = pos[band] @ axis
    pos[band] += (factor - 1.0) * along[:, None] * axis[None, :]
    return FsrLayout(layout.names, layout.section, layout.carrier, pos, layout.normal_local)


def user_traits(user: str) -> dict:
    """What the twin makes of ``user`` besides the fit: segment-length scale, arm
    cross-section ratio, girdle rhythm gain and the seed of the drawn traits (recorded in
    every session's metadata).

    Raises:
        DatasetError: unknown user.
    """
    if user not in PAPER_PROFILES:
        raise DatasetError(f"unknown user {user!r}: choose from {sorted(PAPER_PROFILES)}")
    profile = PAPER_PROFILES[user]
    return {
        "arm_scale": arm_scale(profile),
        "arm_area_ratio": profile.arm_area_ratio(PAPER_PROFILES["train"]),
        "rhythm_gain": rhythm_gain(user),
        "traits_seed": USER_TRAITS_SEED,
    }


@functools.cache
def user_device(user: str) -> SimulatedFsrDevice:
    """The device worn by ``user``'s scaled body (one per user and process)."""
    traits = user_traits(user)
    factor = traits["arm_scale"]
    body = scaled_body(factor, traits["arm_area_ratio"], traits["rhythm_gain"])
    return SimulatedFsrDevice(
        profile=PAPER_PROFILES[user], layout=scaled_layout(body, factor), body=body
    )


def describe_user(user: str) -> dict:
    """The user's measures and what the twin made of them (segment lengths, scale)."""
    profile = PAPER_PROFILES[user]
    device = user_device(user)
    lengths = model_segment_lengths(device.body.model)
    return {
        "user": user,
        "cc_cm": profile.chest_circumference_cm,
        "sw_cm": profile.shoulder_width_cm,
        "uac_cm": profile.upper_arm_circumference_cm,
        **user_traits(user),
        "upper_arm_m": lengths["upper_arm"],
        "forearm_m": lengths["forearm"],
        "arm_mass_kg": float(device.body.model.body_mass[device.body.arm_side_body].sum()),
    }


def generate_session(user: str, session_index: int, n_samples: int, seed: int) -> SessionArrays:
    """A session of ``user`` on their scaled body (a :data:`twin.data.build.SessionGenerator`).

    The same protocol as :func:`twin.data.generate.generate_session` (a new 'mixed' motion and
    a new donning per session); only the body and the fit differ.

    Raises:
        DatasetError: unknown user.
    """
    return simulate_session(
        user_device(user), session_index, n_samples, seed, GENERATOR, user_traits(user)
    )


def users_resume_key() -> dict:
    """What a new user's session depends on besides (generator, seed, user, length): the
    device's and the donning's versions and how the twin builds a user (:data:`USER_MODEL`)."""
    return {**session_resume_key(), "user_model": USER_MODEL}


generate_session.resume_key = users_resume_key  # type: ignore[attr-defined]
