"""Transfer users: MyoArm scaled from SW (muscles to match), its mass and strength from UAC,
its girdle rhythm drawn per user, the band slid along the bone, and sessions from the scaled
body that differ from the training participant's."""

import mujoco
import numpy as np
import pytest

from twin.body.kinematics import ArmKinematics
from twin.body.motion import ArmMotion
from twin.body.profile import PAPER_PROFILES
from twin.data.normalise import pose_of
from twin.errors import DatasetError
from twin.fmg.body import MyoArmBody
from twin.fmg.device import SimulatedFsrDevice
from twin.fmg.labels import arm_labels
from twin.fmg.layout import load_layout
from twin.mocap.retarget import model_segment_lengths
from twin.reproduce.users import (
    RHYTHM_GAIN_RANGE,
    SCALED_SEGMENTS,
    TRANSFER_USERS,
    USER_MODEL,
    arm_scale,
    generate_session,
    rhythm_gain,
    scaled_body,
    scaled_layout,
    user_device,
    users_resume_key,
)


def test_arm_scale_follows_shoulder_width():
    assert arm_scale(PAPER_PROFILES["train"]) == 1.0
    assert arm_scale(PAPER_PROFILES["user2"]) == 1.0  # same SW as the training participant
    assert arm_scale(PAPER_PROFILES["user1"]) == pytest.approx(46 / 44)
    assert arm_scale(PAPER_PROFILES["user3"]) == pytest.approx(50 / 44)


@pytest.fixture(scope="module")
def bodies():
    return MyoArmBody(), scaled_body(1.1)


def test_scaled_body_has_longer_segments_and_matching_muscles(bodies):
    base, big = bodies
    lb, ls = model_segment_lengths(base.model), model_segment_lengths(big.model)
    assert ls["upper_arm"] == pytest.approx(1.1 * lb["upper_arm"], rel=1e-3)
    assert ls["forearm"] == pytest.approx(1.1 * lb["forearm"], rel=1e-3)
    # Length ranges follow each muscle's length at the reference pose.
    d0, d1 = mujoco.MjData(base.model), mujoco.MjData(big.model)
    for m, d in ((base.model, d0), (big.model, d1)):
        mujoco.mj_forward(m, d)
    ratio = d1.actuator_length / d0.actuator_length
    lr_ratio = big.model.actuator_lengthrange / base.model.actuator_lengthrange
    np.testing.assert_allclose(lr_ratio[:, 0], ratio, rtol=1e-5)
    assert ratio.max() > 1.05  # the arm muscles did lengthen


def test_a_thicker_arm_is_heavier_in_proportion_to_its_volume(bodies):
    base = bodies[0]
    thick = scaled_body(1.1, area_ratio=1.5)
    for name in SCALED_SEGMENTS:
        b0, b1 = base.model.body(name), thick.model.body(name)
        assert b1.mass[0] == pytest.approx(1.1 * 1.5 * b0.mass[0], rel=1e-6)
        np.testing.assert_allclose(b1.ipos, 1.1 * b0.ipos, rtol=1e-6, atol=1e-12)
    # The hand keeps its size and mass.
    assert thick.model.body("lunate_r").mass[0] == base.model.body("lunate_r").mass[0]
    # The same length, a thinner arm: lighter, no longer.
    thin = scaled_body(1.0, area_ratio=0.8)
    assert thin.model.body("humerus_r").mass[0] < base.model.body("humerus_r").mass[0]
    assert model_segment_lengths(thin.model) == pytest.approx(model_segment_lengths(base.model))


def test_rhythm_gain_moves_the_girdle_and_not_the_arm_on_the_thorax():
    base, steep = MyoArmBody(), scaled_body(1.0, rhythm=1.3)
    rng = np.random.default_rng(0)
    q = rng.uniform(0.0, 1.0, (20, 7)) * np.array([1.5, 2.0, 1.0, 2.0, 1.0, 0.4, 0.4])
    motion = ArmMotion(np.arange(20) * 0.01, q, np.zeros(20))
    k0, k1 = ArmKinematics(base.spec), ArmKinematics(steep.spec)
    l0, l1 = arm_labels(motion, k0), arm_labels(motion, k1)
    for key in l0:  # the phantoms undo the girdle for the humerus: the same labels
        np.testing.assert_allclose(l1[key], l0[key], atol=1e-9)
    q0, q1 = k0.full_qpos(q), k1.full_qpos(q)
    m = base.model
    # The couplings without a plane term (twin.body.rhythm) scale by the gain exactly.
    for name in ("acromioclavicular_r1_r", "unrothum_r1_r", "sternoclavicular_r3_r"):
        adr = m.jnt_qposadr[m.joint(name).id]
        np.testing.assert_allclose(q1[:, adr] - m.qpos0[adr], 1.3 * (q0[:, adr] - m.qpos0[adr]))


def test_each_new_user_draws_one_rhythm_gain_within_the_population_spread():
    assert rhythm_gain("train") == 1.0
    gains = [rhythm_gain(u) for u in TRANSFER_USERS]
    assert gains == [rhythm_gain(u) for u in TRANSFER_USERS]  # a fixed draw per person
    lo, hi = RHYTHM_GAIN_RANGE
    assert all(lo <= g <= hi for g in gains) and len(set(gains)) == 3
    with pytest.raises(DatasetError, match="unknown user"):
        rhythm_gain("user9")


def test_band_stays_at_the_same_fraction_of_the_humerus(bodies):
    base, big = bodies
    layout = load_layout()
    moved = scaled_layout(big, 1.1, layout)
    band = layout.indices("arm_band")
    others = np.setdiff1d(np.arange(32), band)
    np.testing.assert_array_equal(moved.pos_local[others], layout.pos_local[others])
    m, d = base.model, mujoco.MjData(base.model)
    mujoco.mj_kinematics(m, d)
    elbow_local = d.xmat[m.body("humerus_r").id].reshape(3, 3).T @ (
        d.xpos[m.body("ulna_r").id] - d.xpos[m.body("humerus_r").id]
    )
    axis = elbow_local / np.linalg.norm(elbow_local)
    np.testing.assert_allclose(
        moved.pos_local[band] @ axis, 1.1 * (layout.pos_local[band] @ axis), rtol=1e-9
    )
    radial = lambda p: p - np.outer(p @ axis, axis)  # noqa: E731
    np.testing.assert_allclose(radial(moved.pos_local[band]), radial(layout.pos_local[band]))


def test_a_new_users_session_comes_from_their_own_body():
    s = generate_session("user3", 0, 300, seed=4)
    assert s.counts.shape == (300, 32) and s.meta["arm_scale"] == pytest.approx(50 / 44)
    base = model_segment_lengths(MyoArmBody().model)["upper_arm"]
    # Shoulder to elbow is one rigid segment: the labels carry user3's longer humerus.
    upper = np.linalg.norm(pose_of(s)[:, :3], axis=1)
    np.testing.assert_allclose(upper, 50 / 44 * base, rtol=2e-3)
    assert user_device("user3").profile.name == "user3"
    # user3's thicker arm: stronger muscles, recorded with the session.
    ratio = (34.5 / 28.0) ** 2
    assert s.meta["arm_area_ratio"] == pytest.approx(ratio)
    assert user_device("user3").muscles.strength == pytest.approx(ratio)
    assert users_resume_key()["user_model"] == USER_MODEL
    assert s.meta["rhythm_gain"] == rhythm_gain("user3")


def test_the_reference_user_keeps_myoarm_as_it_is():
    body = scaled_body(arm_scale(PAPER_PROFILES["train"]))
    base = MyoArmBody()
    np.testing.assert_array_equal(body.model.body_mass, base.model.body_mass)
    device = SimulatedFsrDevice()
    assert device.muscles.strength == 1.0
    np.testing.assert_array_equal(device.muscles.gainprm, device.body.model.actuator_gainprm)
