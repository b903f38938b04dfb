"""The plane-dependent scapulohumeral rhythm: girdle differs between planes, humerus does not."""

import mujoco
import numpy as np
import pytest

from twin.body import rhythm
from twin.body.myoarm import MyoArm, apply_couplings


@pytest.fixture(scope="module")
def arm():
    return MyoArm()


def _pose(plane, elv):
    return np.array([plane, elv, 0.0, 0.5, 0.0, 0.0, 0.0])


def _xmat(arm, qpos, body):
    arm.data.qpos[:] = qpos
    mujoco.mj_kinematics(arm.model, arm.data)
    return arm.data.xmat[arm.model.body(body).id].reshape(3, 3).copy()


def _angle_deg(r1, r2):
    return np.degrees(np.arccos(np.clip((np.trace(r1.T @ r2) - 1) / 2, -1, 1)))


def test_girdle_differs_between_planes_at_the_same_elevation(arm):
    # MyoArm's own couplings read elevation only: the scapula would be identical across planes.
    elv = np.radians(120)
    abd, flex = arm.full_qpos(_pose(0.0, elv)), arm.full_qpos(_pose(np.pi / 2, elv))
    assert _angle_deg(_xmat(arm, abd, "scapula_r"), _xmat(arm, flex, "scapula_r")) > 8.0
    assert _angle_deg(_xmat(arm, abd, "clavicle_r"), _xmat(arm, flex, "clavicle_r")) > 5.0
    # The published differences (Ludewig et al. 2009) at 120 degrees, joint by joint.
    adr = {j: arm.model.jnt_qposadr[arm.model.joint(j).id] for j in rhythm.PLANE_TERMS}
    diff = np.degrees(flex - abd)
    assert diff[adr["sternoclavicular_r2_r"]] == pytest.approx(10.0, abs=0.01)  # less retraction
    assert diff[adr["acromioclavicular_r2_r"]] == pytest.approx(10.0, abs=0.01)  # internal rot.
    assert diff[adr["acromioclavicular_r3_r"]] == pytest.approx(-5.0, abs=0.01)  # upward rot.


def test_rhythm_vanishes_at_rest_and_in_the_scapular_plane(arm):
    ref = arm.full_qpos(_pose(rhythm.PLANE_REF_RAD, 1.5))
    couplings = [
        type(c)(
            c.dependent_qpos, c.independent_qpos, c.dependent_ref, c.independent_ref, c.coefficients
        )
        for c in arm.couplings
    ]
    plain = np.broadcast_to(arm.model.qpos0, ref.shape).copy()
    plain[arm.arm_qpos_adr] = _pose(rhythm.PLANE_REF_RAD, 1.5)
    apply_couplings(couplings, plain)
    np.testing.assert_allclose(ref, plain, atol=1e-12)
    hanging = arm.full_qpos(_pose(0.0, 0.0))
    plain[arm.arm_qpos_adr] = _pose(0.0, 0.0)
    apply_couplings(couplings, plain)
    np.testing.assert_allclose(hanging, plain, atol=1e-12)


def test_humerus_orientation_relative_to_thorax_is_kept(arm):
    # The phantoms take the opposite offsets: only the glenohumeral centre moves.
    q = _pose(0.2, 2.0)
    with_rhythm = arm.full_qpos(q)
    couplings = [
        type(c)(
            c.dependent_qpos, c.independent_qpos, c.dependent_ref, c.independent_ref, c.coefficients
        )
        for c in arm.couplings
    ]
    plain = np.broadcast_to(arm.model.qpos0, with_rhythm.shape).copy()
    plain[arm.arm_qpos_adr] = q
    apply_couplings(couplings, plain)
    assert _angle_deg(_xmat(arm, with_rhythm, "humerus_r"), _xmat(arm, plain, "humerus_r")) < 0.01
    assert _angle_deg(_xmat(arm, with_rhythm, "scapula_r"), _xmat(arm, plain, "scapula_r")) > 1.0
