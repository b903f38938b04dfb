"""Tissue mechanics: weights from the model geometry, bulge, hardness, skin displacement."""

import dataclasses

import numpy as np
import pytest

from twin.body.motion import ArmMotion
from twin.fmg.body import MyoArmBody
from twin.fmg.donning import don
from twin.fmg.layout import load_layout
from twin.fmg.muscles import MuscleModel
from twin.fmg.tissue import TissueModel, point_segment_distance


@pytest.fixture(scope="module")
def parts():
    body = MyoArmBody()
    muscles = MuscleModel(body)
    layout = load_layout()
    d = don(layout, 0, 0, np.array([0.0, 0.0, -1.0]), np.array([0.0, 0.0, 1.0]))
    return body, muscles, layout, TissueModel(body, muscles, layout, d)


def _hold(q, cc=0.0, n=5):
    return ArmMotion(np.arange(n) * 0.01, np.tile(q, (n, 1)), np.full(n, cc))


POSE = np.array([1.2, 0.9, 0.0, 1.0, 0.0, 0.0, 0.0])


def test_point_segment_distance():
    a, b = np.array([0.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    p = np.array([[0.5, 2.0, 0.0], [-3.0, 4.0, 0.0], [2.0, 0.0, 0.0]])
    np.testing.assert_allclose(point_segment_distance(p, a, b), [2.0, 5.0, 1.0])


def test_band_buttons_see_the_triceps_and_the_back_sees_no_forearm(parts):
    body, muscles, layout, tissue = parts
    w = tissue.weights(body.state(_hold(POSE)))[2]
    names = [muscles.names[j] for j in tissue.group_muscle]
    for i in layout.indices("arm_band"):
        tri = max(
            w[k]
            for k in range(len(w))
            if tissue.group_sensor[k] == i and names[k].startswith("TRI")
        )
        assert tri > 0.3
    forearm = {"FCR", "FCU", "ECRL", "ECU", "PT", "PQ", "BRD"}
    back = set(layout.indices("harness_back"))
    assert not any(tissue.group_sensor[k] in back and names[k] in forearm for k in range(len(w)))


def test_forces_are_non_negative_and_follow_muscles(parts):
    body, muscles, layout, tissue = parts
    st = body.state(_hold(POSE))
    ms = muscles(st)
    f = tissue.forces_n(st, ms)
    assert f.shape == (5, 32) and (f >= 0).all()
    # Contracting the triceps harder (same pose) presses the band's buttons harder.
    act = ms.activation.copy()
    force = ms.force_n.copy()
    for name in ("TRIlong", "TRIlat", "TRImed"):
        j = muscles.names.index(name)
        act[:, j] = 0.8
        force[:, j] = 0.8 * ms.max_force_n[j]
    harder = tissue.forces_n(st, dataclasses.replace(ms, activation=act, force_n=force))
    band = layout.indices("arm_band")
    assert (harder[:, band] > f[:, band] + 0.05).all()


def test_moving_scapula_presses_the_harness_and_not_the_band(parts):
    body, _, layout, tissue = parts
    rest = tissue.skin_compression_m(body.state(body.rest_motion()))
    raised = tissue.skin_compression_m(body.state(_hold(np.array([1.2, 1.6, 0, 0.5, 0, 0, 0]))))
    np.testing.assert_allclose(rest, 0.0, atol=1e-9)
    assert np.abs(raised[:, layout.indices("arm_band")]).max() == 0.0
    assert np.abs(raised[:, layout.indices("harness_back")]).max() > 0.003


@pytest.mark.slow
def test_no_nan_or_saturated_counts_over_random_in_range_poses(parts):
    # 10^5 static poses drawn uniformly within MyoArm's joint ranges (girdle coupled): every
    # button force finite and in a physical range, no channel saturated by a model bug.
    from twin.fmg import fsr

    body, muscles, _layout, tissue = parts
    rng = np.random.default_rng(2024)
    lo, hi = body.arm_range_rad.T
    n_total, chunk = 100_000, 2500
    worst = 0.0
    for _ in range(n_total // chunk):
        q = rng.uniform(lo, hi, (chunk, 7))
        qpos = body.full_qpos(q)
        zero = np.zeros((chunk, body.model.nv))
        st = body._state(np.zeros(chunk), qpos, zero, zero, rng.uniform(0, 1, chunk))
        ms = muscles(st)
        assert np.isfinite(ms.activation).all() and np.isfinite(ms.fibre_length_norm).all()
        f = tissue.forces_n(st, ms)
        assert np.isfinite(f).all() and (f >= 0).all()
        worst = max(worst, float(f.max()))
        counts = fsr.static_counts(f)
        assert (counts < 1023).all()
    # A bulge of a few mm on a ~100 N/m holder plus ~1 N preload: newtons, not tens of them.
    assert worst < 15.0


def _crosses_vectorised(a: np.ndarray, b: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Moeller-Trumbore for every segment against every triangle, in numpy."""
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    o, d = a[:, None, :], (b - a)[:, None, :]
    p = np.cross(d, e2[None])
    det = (e1[None] * p).sum(-1)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = o - v0[None]
    u = (tv * p).sum(-1) * inv
    q = np.cross(tv, e1[None])
    v = (d * q).sum(-1) * inv
    t = (e2[None] * q).sum(-1) * inv
    return (ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1)).any(axis=1)


def test_segments_cross_bone_matches_the_vectorised_test_of_every_pair():
    from twin.fmg.tissue import segments_cross_bone

    rng = np.random.default_rng(4)
    tri = rng.uniform(-0.1, 0.1, size=(400, 3, 3))
    a = rng.uniform(-0.12, 0.12, size=(300, 3))
    b = a + rng.normal(0, 0.04, size=(300, 3))
    b[:5] = a[:5]  # zero-length segments cross nothing
    expected = _crosses_vectorised(a, b, tri)
    assert 0 < expected.sum() < len(a)  # both kinds present
    np.testing.assert_array_equal(segments_cross_bone(a, b, tri), expected)


def test_band_lags_the_humerus_axial_rotation(parts):
    from twin.fmg.tissue import BAND_AXIAL_FOLLOW

    body, _, layout, tissue = parts
    band = np.array([s == "arm_band" for s in layout.section])
    q0 = POSE.copy()
    q1 = POSE.copy()
    q1[2] = q0[2] + 0.6  # 0.6 rad more external rotation
    pos = []
    for q in (q0, q1):
        st = body.state(_hold(q))
        p, _ = tissue._buttons(st)
        hum = tissue.carrier[band][0]
        # Band sites in the humerus's frame: the lag shows as a turn about its long axis.
        pos.append((p[2, band] - st.xpos[2, hum]) @ st.xmat[2, hum])
    axis = tissue.rot_axis_local
    c = tissue.rot_anchor_local

    def turn(a, b):
        ra = a - c - np.outer((a - c) @ axis, axis)
        rb = b - c - np.outer((b - c) @ axis, axis)
        cosang = (ra * rb).sum(1) / np.linalg.norm(ra, axis=1) / np.linalg.norm(rb, axis=1)
        sign = np.sign(np.cross(ra, rb) @ axis)
        return sign * np.arccos(np.clip(cosang, -1, 1))

    np.testing.assert_allclose(turn(pos[0], pos[1]), -(1 - BAND_AXIAL_FOLLOW) * 0.6, atol=1e-9)
    # The torso's buttons do not turn with the arm.
    st0, st1 = body.state(_hold(q0)), body.state(_hold(q1))
    np.testing.assert_allclose(tissue._buttons(st0)[0][2, ~band], tissue._buttons(st1)[0][2, ~band])


def test_posterior_shoulder_skin_partly_follows_the_humerus(parts):
    from twin.fmg.tissue import SKIN_FOLLOW_BODIES

    body, _, layout, tissue = parts
    hum = SKIN_FOLLOW_BODIES.index("humerus_r")
    band = np.array([s == "arm_band" for s in layout.section])
    assert (tissue.beta.sum(axis=1) <= 1.0 + 1e-12).all() and (tissue.beta[band] == 0).all()
    near = tissue.beta[:, hum] > 0.0
    assert 1 <= near.sum() <= 8  # the lateral edge of the harness, not the whole back
    # Humeral rotation moves no girdle bone: only the buttons the humerus drags feel it.
    q1 = POSE.copy()
    q1[2] += 0.5
    d0 = tissue.skin_compression_m(body.state(_hold(POSE)))[2]
    d1 = tissue.skin_compression_m(body.state(_hold(q1)))[2]
    moved = np.abs(d1 - d0) > 1e-6
    assert moved[near].any() and not moved[~near].any()
