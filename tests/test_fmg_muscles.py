"""Muscle states: MuJoCo's muscle curves, static optimisation, co-contraction, proxies."""

import dataclasses

import mujoco
import numpy as np
import pytest

import twin.fmg.muscles as muscles_module
from twin.body.motion import ArmMotion
from twin.fmg.body import MyoArmBody
from twin.fmg.muscles import GIRDLE_JOINTS, MuscleModel, muscle_curves, solve_activations


@pytest.fixture(scope="module")
def model():
    return MuscleModel(MyoArmBody())


def _hold(q, cc, n=5):
    return ArmMotion(np.arange(n) * 0.01, np.tile(q, (n, 1)), np.full(n, cc))


POSE = np.array([1.2, 1.0, 0.0, 1.2, 0.0, 0.0, 0.0])


def test_curves_match_mujoco(model):
    m = model.model
    rng = np.random.default_rng(0)
    lr = m.actuator_lengthrange
    length = lr[:, 0] + rng.uniform(-0.1, 1.1, (4, m.nu)) * (lr[:, 1] - lr[:, 0])
    vel = rng.normal(0.0, 0.3, (4, m.nu))
    gain, passive, _ = muscle_curves(length, vel, m.actuator_gainprm, m.actuator_biasprm, lr)
    for k in range(4):
        for i in range(0, m.nu, 5):
            g = mujoco.mju_muscleGain(
                length[k, i], vel[k, i], lr[i], m.actuator_acc0[i], m.actuator_gainprm[i, :9]
            )
            p = mujoco.mju_muscleBias(
                length[k, i], lr[i], m.actuator_acc0[i], m.actuator_biasprm[i, :9]
            )
            assert abs(g + gain[k, i]) < 1e-9 and abs(p + passive[k, i]) < 1e-9


def test_bounded_solve_meets_feasible_torques():
    rng = np.random.default_rng(1)
    A = rng.normal(0.0, 10.0, (20, 3, 12))
    a_true = rng.uniform(0.0, 0.6, (20, 12))
    b = (A @ a_true[..., None])[..., 0]
    a = solve_activations(A, b, np.zeros((20, 12)))
    assert a.min() >= 0.0 and a.max() <= 1.0
    assert np.abs((A @ a[..., None])[..., 0] - b).max() < 0.5
    # Minimal effort: never more than the activation that produced the torques.
    assert (np.square(a).sum(1) <= np.square(a_true).sum(1) + 1e-6).all()


def test_static_optimisation_balances_the_arm(model):
    st = model.body.state(_hold(POSE, 0.0))
    ms = model(st)
    assert ms.activation.shape == (5, model.n_muscles)
    assert ms.torque_residual_nm.max() < 0.5
    # Holding the arm forward and up needs the deltoid more than a hanging arm does.
    rest = model(model.body.state(model.body.rest_motion()))
    delt = model.names.index("DELT1")
    assert ms.activation[2, delt] > rest.activation[1, delt] + 0.05


def test_a_stronger_arm_holds_the_same_pose_with_less_activation(model):
    strong = MuscleModel(model.body, strength=1.5)
    np.testing.assert_allclose(strong.max_force_n, 1.5 * model.max_force_n)
    st = model.body.state(_hold(POSE, 0.0))
    weak_ms, strong_ms = model(st), strong(st)
    # The same torques: the forces that balance the arm change little, the effort falls.
    assert strong_ms.torque_residual_nm.max() < 0.5
    delt = model.names.index("DELT1")
    assert strong_ms.activation[2, delt] < 0.8 * weak_ms.activation[2, delt]
    assert abs(strong_ms.force_n[2, delt] - weak_ms.force_n[2, delt]) < (
        0.25 * weak_ms.force_n[2, delt]
    )
    with pytest.raises(ValueError, match="strength must be > 0"):
        MuscleModel(model.body, strength=0.0)


def test_co_contraction_raises_antagonists_at_the_same_pose(model):
    relaxed = model(model.body.state(_hold(POSE, 0.0)))
    stiff = model(model.body.state(_hold(POSE, 1.0)))
    for name in ("BIClong", "TRIlong", "TRIlat", "DELT3", "PECM1"):
        j = model.names.index(name)
        assert stiff.activation[2, j] > relaxed.activation[2, j] + 0.1, name
    assert stiff.torque_residual_nm.max() < 1.0


def test_trapezius_proxies_follow_the_girdle_torque_demand(model):
    def at(q):
        st = model.body.state(_hold(np.array(q), 0.0))
        ms = model(st)
        return st, ms

    ut = model.names.index("TRAPupper")
    # Abduction at 90 degrees asks the girdle for more clavicle elevation torque than flexion
    # at 90 degrees; the upper trapezius follows that demand (the old fixed share of the
    # elevation torque moved the other way).
    st_abd, abd = at([0.0, 1.57, 0, 0.3, 0, 0, 0])
    st_flex, flex = at([1.57, 1.57, 0, 0.3, 0, 0, 0])
    d_abd = model.girdle_demand_nm(st_abd, abd.force_n[:, : model.n_myo])[2]
    d_flex = model.girdle_demand_nm(st_flex, flex.force_n[:, : model.n_myo])[2]
    sc_elev = list(GIRDLE_JOINTS).index("sternoclavicular_r3_r")
    assert d_abd[sc_elev] > d_flex[sc_elev] + 3.0
    assert abd.activation[2, ut] > flex.activation[2, ut] + 0.05
    # The moment arms come from the geometry: a finite difference of the proxy length.
    st = st_abd
    arms = model.proxy_moment_arms(st)[2]
    m, d = model.model, model.body.data
    eps = 1e-6
    for g, j in enumerate(model.girdle_jnt):
        q = st.qpos[2].copy()
        adr = m.jnt_qposadr[j]
        lengths = []
        for sign in (1, -1):
            q2 = q.copy()
            q2[adr] += sign * eps
            d.qpos[:] = q2
            mujoco.mj_kinematics(m, d)
            xs = dataclasses.replace(
                st, xpos=d.xpos.copy()[None], xmat=d.xmat.reshape(-1, 3, 3).copy()[None]
            )
            lengths.append(model.proxy_lengths(xs)[0])
        np.testing.assert_allclose(arms[:, g], (lengths[0] - lengths[1]) / (2 * eps), atol=1e-5)
    assert abd.fibre_length_norm[2, ut] < 1.0  # the clavicle elevated: the UT shortened


def test_length_ranges_hold_every_muscle_in_a_physiological_band(model):
    # myo-sim's LAT1 range (0.377-0.454 m) missed its path (0.25-0.35 m): fibre length < 0.
    from twin.fmg.tissue import FIBRE_LENGTH_BAND

    m = model.model
    rng = np.random.default_rng(7)
    lo, hi = model.body.arm_range_rad.T
    q = rng.uniform(lo, hi, (400, 7))
    qpos = model.body.full_qpos(q)
    length = np.empty((len(q), m.nu))
    for k in range(len(q)):
        model.body.data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(m, model.body.data)
        mujoco.mj_tendon(m, model.body.data)
        mujoco.mj_transmission(m, model.body.data)
        length[k] = model.body.data.actuator_length
    _, _, L = muscle_curves(
        length, np.zeros_like(length), m.actuator_gainprm, m.actuator_biasprm, model.length_range
    )
    rng0, rng1 = m.actuator_gainprm[:, 0], m.actuator_gainprm[:, 1]
    lmin, lmax = m.actuator_gainprm[:, 4], m.actuator_gainprm[:, 5]
    assert np.isfinite(L).all()
    # Every muscle inside its force-length curve's support, never below zero; those the arm
    # moves within their own normalised range (MuJoCo's definition of lengthrange), with a
    # margin for poses the sample that made the range missed.
    assert (L > 0.0).all() and (lmin <= L).all() and (lmax >= L).all()
    moves = np.ptp(length, axis=0) > 0.005
    assert moves.sum() > 40
    assert (L[:, moves] > rng0[moves] - 0.1).all() and (L[:, moves] < rng1[moves] + 0.1).all()
    lat1 = model.names.index("LAT1")
    assert FIBRE_LENGTH_BAND[0] - 0.1 < L[:, lat1].min() and L[:, lat1].max() < 1.8


def test_inequality_rows_hold_where_the_bounds_allow():
    rng = np.random.default_rng(2)
    A = rng.normal(0.0, 10.0, (30, 3, 12))
    a_true = rng.uniform(0.1, 0.5, (30, 12))
    b = (A @ a_true[..., None])[..., 0]
    G = rng.normal(0.0, 1.0, (30, 2, 12))
    h = (G @ a_true[..., None])[..., 0] + 0.05  # a_true satisfies them: feasible
    free = solve_activations(A, b, np.zeros((30, 12)))
    held = solve_activations(A, b, np.zeros((30, 12)), 10.0 * G, 10.0 * h)
    viol_free = ((G @ free[..., None])[..., 0] - h).max(axis=1)
    viol_held = ((G @ held[..., None])[..., 0] - h).max(axis=1)
    assert (viol_free > 0.0).sum() >= 5  # the test means something
    assert viol_held.max() < 0.2 * viol_free.max()
    assert (viol_held <= np.maximum(viol_free, 0.0) + 1e-9).all()
    # Frames whose unconstrained solution met the rows still meet them.
    assert (viol_held[viol_free <= 0.0] <= 1e-9).all()


def test_glenoid_faces_lateral_and_forward_in_the_scapular_plane(model):
    rest = model.body.state(model.body.rest_motion())
    n, axes = model.glenoid_frame(rest)
    lateral, anterior = np.array([-1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0])
    assert n[0] @ lateral > np.cos(np.radians(40))
    assert 0.2 < n[0] @ anterior < 0.7  # scapular plane ~30 deg anterior of coronal
    np.testing.assert_allclose(axes[0].T @ axes[0], np.eye(2), atol=1e-12)
    np.testing.assert_allclose(axes[0].T @ n[0], 0.0, atol=1e-12)


def test_stability_keeps_the_glenoid_load_closer_to_the_fossa(model, monkeypatch):
    """Held poses over planes 0-90 and elevations 30-90: the load's worst pyramid violation."""
    poses = [(p, e) for p in (0.0, 0.5, 1.0, 1.5) for e in (0.5, 1.0, 1.5)]
    q = np.repeat([[p, e, 0.0, 0.4, 0.0, 0.0, 0.0] for p, e in poses], 7, axis=0)
    st = model.body.state(ArmMotion(np.arange(len(q)) * 0.01, q, np.zeros(len(q))))
    mid = np.arange(3, len(q), 7)

    def violation() -> tuple[np.ndarray, np.ndarray]:
        """Per held pose: the worst face's excess (N) and the torque residual (N m)."""
        ms = model(st)
        gain, passive, _ = muscle_curves(
            st.actuator_length,
            st.actuator_velocity,
            model.model.actuator_gainprm,
            model.model.actuator_biasprm,
            model.length_range,
        )
        G, h = model.stability_rows(st, gain, passive)
        a = ms.activation[:, : model.n_myo]
        return ((G @ a[..., None])[..., 0] - h).max(axis=1)[mid], ms.torque_residual_nm[mid]

    with_rows, residual = violation()
    monkeypatch.setattr(muscles_module, "GH_STABILITY_WEIGHT", 0.0)
    without_rows, _ = violation()
    assert (without_rows > 0.0).sum() >= 3  # unconstrained, the load leaves the fossa
    assert (with_rows <= np.maximum(without_rows, 0.0) + 1e-6).all()
    assert with_rows.sum() < 0.8 * np.maximum(without_rows, 0.0).sum()
    assert residual.max() < 1.0  # the joint moments are still met
