"""Holder tension: the band's loop and the strap's columns, their geometry and their forces."""

import dataclasses

import numpy as np
import pytest

from twin.body.motion import ArmMotion
from twin.fmg import tension
from twin.fmg.device import SimulatedFsrDevice
from twin.fmg.tension import ring_muscles, strap_columns, wrap_geometry
from twin.fmg.tissue import TissueModel


@pytest.fixture(scope="module")
def parts():
    device = SimulatedFsrDevice()  # its donning turns the band about the humerus's own axis
    body, muscles, layout = device.body, device.muscles, device.layout
    return body, muscles, layout, TissueModel(body, muscles, layout, device.don(0, 0))


def _arc(radius_m: float, angles_deg: np.ndarray, x_m: float) -> tuple[np.ndarray, np.ndarray]:
    phi = np.radians(angles_deg)
    out = np.stack([np.zeros_like(phi), np.sin(phi), np.cos(phi)], axis=1)
    return out * radius_m + [x_m, 0.0, 0.0], -out


def test_wrap_geometry_of_a_circular_arc():
    pos, nrm = _arc(0.05, np.array([60.0, 40.0, 20.0, 0.0]), 0.0)
    wrap, radius = wrap_geometry(pos, nrm)
    np.testing.assert_allclose(np.degrees(wrap), 20.0, rtol=1e-9)
    # Chord over angle, 2 r sin(a / 2) / a: 0.5 % short of the radius for 20-degree steps.
    np.testing.assert_allclose(radius, 0.05 * np.sin(np.radians(10)) / np.radians(10))
    with pytest.raises(ValueError, match="at least 2 buttons"):
        wrap_geometry(pos[:1], nrm[:1])


def test_strap_columns_split_across_the_strap_and_keep_their_order():
    a_pos, a_nrm = _arc(0.06, np.array([70.0, 45.0, 20.0]), -0.075)
    b_pos, b_nrm = _arc(0.05, np.array([70.0, 45.0, 20.0]), -0.11)
    pos, nrm = np.vstack([a_pos, b_pos, [[0, 0, 0]]]), np.vstack([a_nrm, b_nrm, [[0, 0, 1]]])
    on = np.array([True] * 6 + [False])
    cols = strap_columns(pos, nrm, on)
    assert sorted(map(tuple, cols)) == [(0, 1, 2), (3, 4, 5)]
    flat = np.tile([[0.0, 0.0, 1.0]], (7, 1))
    with pytest.raises(ValueError, match="parallel"):
        strap_columns(pos, flat, on)


def test_ring_muscles_are_the_ones_crossing_the_plane_near_the_axis():
    centre, axis = np.zeros(3), np.array([0.0, 0.0, 1.0])
    seg_a = np.array([[0.03, 0.0, -0.1], [0.2, 0.0, -0.1], [0.03, 0.0, 0.05], [0.0, 0.02, -0.01]])
    seg_b = np.array([[0.03, 0.0, 0.1], [0.2, 0.0, 0.1], [0.03, 0.0, 0.2], [0.0, 0.02, 0.0]])
    # Muscle 0 crosses near the axis, 1 crosses far out, 2 stays above the plane, 3 ends on it.
    hit = ring_muscles(seg_a, seg_b, np.array([0, 1, 2, 3]), 5, centre, axis, 0.07)
    # Muscle 4 has no belly segment at all.
    assert hit.tolist() == [True, False, False, True, False]


def test_band_ring_holds_the_arm_muscles_and_its_radius_is_the_arms(parts):
    _, muscles, layout, tissue = parts
    held = tissue.tension
    ring = {muscles.names[j] for j in np.flatnonzero(held.ring_share)}
    assert {"BIClong", "BICshort", "TRIlong", "TRIlat"} <= ring
    assert not ring & {"FCR", "ECRL", "PT", "LAT1", "INFSP", "TRAPupper"}
    assert held.ring_share.sum() == pytest.approx(1.0)
    # The layout puts the band's buttons on the paper participant's 28 cm upper arm.
    assert 2 * np.pi * held.band_radius_m == pytest.approx(0.28, rel=0.05)
    assert len(held.strap_columns) == 2
    assert sorted(np.concatenate(held.strap_columns)) == list(layout.indices("shoulder_strap"))


def test_a_biceps_bulge_presses_every_band_button_and_nothing_else(parts):
    _, muscles, layout, tissue = parts
    held = tissue.tension
    n_t, n = 3, len(layout.names)
    bulge = np.zeros((n_t, muscles.n_muscles))
    bulge[:, muscles.names.index("BIClong")] = [0.0, 0.002, 0.004]
    f = held.forces_n(bulge, np.zeros((n_t, n)), np.zeros((n_t, n)))
    band = layout.indices("arm_band")
    growth = 2 * np.pi * 0.004 * held.ring_share[muscles.names.index("BIClong")]
    expected = tension.K_BAND_N_PER_M * growth * tension.BUTTON_CONTACT_M / held.band_radius_m
    np.testing.assert_allclose(f[2, band], expected, rtol=1e-9)
    np.testing.assert_allclose(f[1, band], expected / 2, rtol=1e-9)
    assert (f[:, np.setdiff1d(np.arange(n), band)] == 0).all() and (f[0] == 0).all()


def test_raising_the_surface_under_one_strap_column_presses_only_that_column(parts, monkeypatch):
    _, muscles, layout, tissue = parts
    held = tissue.tension
    col, other = held.strap_columns
    out = np.zeros((1, len(layout.names)))
    out[0, col] = 0.005
    none = np.zeros((1, muscles.n_muscles))
    f = held.forces_n(none, out, np.zeros_like(out))
    stretch = 0.005 * held.wrap_rad[col].sum()
    expected = tension.K_STRAP_N_PER_M * stretch * tension.BUTTON_CONTACT_M / held.radius_m[col]
    np.testing.assert_allclose(f[0, col], expected, rtol=1e-9)
    assert (f[0, other] == 0).all() and (f[0, layout.indices("harness_back")] == 0).all()
    # Every button of the column feels the stretch, including those whose own surface is still.
    out2 = np.zeros_like(out)
    out2[0, col[0]] = 0.005
    assert (held.forces_n(none, out2, np.zeros_like(out2))[0, col[1:]] > 0).all()
    # Skin dragged out by the girdle stretches it the same way, unless the strap rides on it.
    np.testing.assert_allclose(held.forces_n(none, np.zeros_like(out), out), f, rtol=1e-12)
    monkeypatch.setattr(tension, "STRAP_STRETCH_FROM_SKIN", False)
    assert (held.forces_n(none, np.zeros_like(out), out) == 0).all()
    np.testing.assert_allclose(held.forces_n(none, out, np.zeros_like(out)), f, rtol=1e-12)


def test_strap_friction_attenuates_a_stretch_by_the_capstan_factor(parts, monkeypatch):
    _, muscles, layout, tissue = parts
    held = tissue.tension
    col = held.strap_columns[0]
    out = np.zeros((1, len(layout.names)))
    out[0, col[0]] = 0.005
    none = np.zeros((1, muscles.n_muscles))
    even = held.forces_n(none, out, np.zeros_like(out))[0, col] * held.radius_m[col]
    monkeypatch.setattr(tension, "STRAP_FRICTION_MU", 0.5)
    rubbed = held.forces_n(none, out, np.zeros_like(out))[0, col] * held.radius_m[col]
    # Tension (force x radius) at the stretched button unchanged, falling by exp(-mu theta).
    arc = held.arc_rad[col]
    assert np.all(np.diff(arc) > 0) and arc[0] == 0
    np.testing.assert_allclose(rubbed, even * np.exp(-0.5 * arc), rtol=1e-9)


def test_a_biceps_contraction_tightens_the_band_through_the_tissue_model(parts, monkeypatch):
    body, muscles, layout, tissue = parts
    q = np.array([1.2, 0.9, 0.0, 1.0, 0.0, 0.0, 0.0])
    st = body.state(ArmMotion(np.arange(3) * 0.01, np.tile(q, (3, 1)), np.zeros(3)))
    ms = muscles(st)
    bic = [muscles.names.index("BIClong"), muscles.names.index("BICshort")]
    act = ms.activation.copy()
    act[1, bic] = 1.0
    contracted = dataclasses.replace(ms, activation=act)
    band = layout.indices("arm_band")
    f = tissue.forces_n(st, contracted)
    monkeypatch.setattr(tension, "K_BAND_N_PER_M", 0.0)
    f_slack = tissue.forces_n(st, contracted)
    # The biceps lies in front, away from the band's buttons: the band's tension carries it.
    assert (f[1, band] - f[0, band] > f_slack[1, band] - f_slack[0, band] + 0.01).all()
