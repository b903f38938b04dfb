"""Body state of the replayed arm: MuJoCo kinematics, tendons and inverse dynamics."""

import copy
import dataclasses

import mujoco
import numpy as np
import pytest

from twin.body.motion import ArmMotion
from twin.fmg.body import BodyState, MyoArmBody


@pytest.fixture(scope="module")
def body():
    return MyoArmBody()


def _motion(n=60):
    t = np.arange(n) * 0.01
    q = np.zeros((n, 7))
    q[:, 0] = 0.8
    q[:, 1] = 0.6 + 0.5 * np.sin(2.0 * t)
    q[:, 3] = 1.2 + 0.6 * np.sin(3.0 * t)
    q[:, 4] = 0.3 * np.sin(t)
    return ArmMotion(t, q, np.full(n, 0.2))


def test_body_state_carries_no_labels():
    names = {f.name for f in dataclasses.fields(BodyState)}
    assert not any("elbow" in n or "wrist" in n or "shoulder" in n for n in names)


def test_chunks_equal_the_whole(body):
    motion = _motion()
    whole = body.state(motion)
    part = body.state(motion, 20, 40)
    np.testing.assert_allclose(part.qacc, whole.qacc[20:40])
    np.testing.assert_allclose(part.actuator_length, whole.actuator_length[20:40])
    np.testing.assert_allclose(part.moment, whole.moment[20:40])


def test_inverse_dynamics_agrees_with_mj_inverse_on_the_independent_coordinates(body):
    motion = _motion()
    st = body.state(motion, 30, 31)
    # The girdle follows the plane-dependent rhythm (twin/body/rhythm.py), which MuJoCo's
    # one-joint polynomial equalities cannot express: the twin never hands the girdle to the
    # constraint solver, so inverse dynamics is compared without them, on every DoF.
    m = copy.copy(body.model)
    m.eq_active0[:] = 0
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = st.qpos[0], st.qvel[0], st.qacc[0]
    mujoco.mj_inverse(m, d)
    np.testing.assert_allclose(d.qfrc_inverse, st.qfrc_required[0], atol=1e-6)
    # Actuator lengths and moment arms are MuJoCo's.
    np.testing.assert_allclose(d.actuator_length, st.actuator_length[0])


def test_coupling_jacobian_matches_finite_differences(body):
    q = np.array([[0.7, 1.0, 0.1, 1.0, 0.0, 0.0, 0.0]])
    eps = 1e-6
    jac = body.coupling_jacobian(body.full_qpos(q))[0]
    for col, joint in ((1, "shoulder_elv_r"), (0, "elv_angle_r")):  # the rhythm reads both
        k = list(body.independent_qpos).index(body.model.jnt_qposadr[body.model.joint(joint).id])
        dq = np.zeros_like(q)
        dq[0, col] = eps
        fd = (body.full_qpos(q + dq) - body.full_qpos(q - dq))[0] / (2 * eps)
        np.testing.assert_allclose(jac[:, k], fd, atol=1e-6)


def test_short_motion_is_refused(body):
    with pytest.raises(ValueError, match="at least 3 frames"):
        body.state(ArmMotion(np.array([0.0, 0.01]), np.zeros((2, 7)), np.zeros(2)))


def test_humerus_pull_follows_the_wrapped_path_across_the_shoulder(body):
    st = body.state(_motion(5))
    pull = st.humerus_pull[2]
    names = [body.model.actuator(i).name for i in range(body.model.nu)]
    norms = np.linalg.norm(pull, axis=1)
    crossing = {n for n, v in zip(names, norms, strict=True) if v > 0.5}
    # Every muscle from the girdle or thorax to the arm, and none that starts on the humerus.
    assert {"DELT1", "DELT2", "DELT3", "SUPSP", "INFSP", "SUBSC", "TMIN", "TMAJ"} <= crossing
    assert {"PECM1", "LAT1", "CORB", "TRIlong", "BIClong", "BICshort"} <= crossing
    assert not crossing & {"TRIlat", "TRImed", "BRA", "BRD", "ECRL", "FCU", "PT"}
    np.testing.assert_allclose(norms[norms > 0.5], 1.0, atol=1e-9)
    # At the hanging pose the middle deltoid pulls the humerus up, the latissimus back and in.
    rest = body.state(body.rest_motion()).humerus_pull[1]
    assert rest[names.index("DELT2"), 2] > 0.8
    lat = rest[names.index("LAT1")]
    assert lat[1] > 0.5 and lat[0] > 0.0  # +y posterior, +x medial for the right arm
