"""Donning: seeded re-fit each session; the wearer's measures change the fit."""

import numpy as np
import pytest

from twin.body.profile import PAPER_PROFILES
from twin.fmg.donning import REFERENCE_PROFILE, don
from twin.fmg.layout import load_layout

AXIS = np.array([0.0, 0.0, -1.0])
LATERAL = np.array([0.0, 0.0, 1.0])


@pytest.fixture(scope="module")
def layout():
    return load_layout()


def _don(layout, seed, session=0, profile=REFERENCE_PROFILE):
    return don(layout, seed, session, AXIS, LATERAL, profile)


def test_same_seed_same_fit_other_seed_other_fit(layout):
    a, b, c = _don(layout, 5), _don(layout, 5), _don(layout, 6)
    np.testing.assert_array_equal(a.pos_local, b.pos_local)
    np.testing.assert_array_equal(a.preload_n, b.preload_n)
    assert np.abs(a.pos_local - c.pos_local).max() > 1e-3
    assert not np.allclose(a.preload_n, c.preload_n)
    assert _don(layout, 5, session=1).record()["session"] == 1
    shift = np.linalg.norm(a.pos_local - layout.pos_local, axis=1)
    assert shift.max() < 0.06  # centimetres, not decimetres


def test_profile_changes_the_fit(layout):
    band = layout.indices("arm_band")
    big_arm = PAPER_PROFILES["user3"]  # UAC 34.5 cm vs 28 cm
    ref, big = _don(layout, 1), _don(layout, 1, profile=big_arm)
    assert (big.preload_n[band] > 1.5 * ref.preload_n[band]).all()
    # Wider shoulders (50 vs 44 cm): the harness sits more medially (against LATERAL).
    back = layout.indices("harness_back")
    d = (big.pos_local[back] - ref.pos_local[back]) @ LATERAL
    assert np.allclose(d, d[0]) and d[0] < -0.01


def test_warm_up_relaxes_preload_and_warms_sensors(layout):
    d = _don(layout, 2)
    t = np.array([0.0, 60.0, 3600.0])
    p = d.preload_at(t)
    assert (p[0] > p[1]).all() and (p[1] > p[2]).all()
    assert (p[2] > 0.85 * p[0]).all()
    temp = d.temperature_rise_at(t)
    assert temp[0] == 0.0 and 2.5 < temp[2] < 7.5


def test_every_drawn_value_lies_in_its_physical_range(layout):
    from twin.fmg.donning import DONNING_SPEC, draw_values

    for session in range(20):
        values = draw_values(11, session, len(layout.names))
        for v in DONNING_SPEC:
            x = np.atleast_1d(values[v.name])
            assert len(x) == (len(layout.names) if v.per_button else 1)
            assert (x >= v.low).all() and (x <= v.high).all(), v.name
        assert all(v.source for v in DONNING_SPEC)


def test_per_button_scatter_no_larger_than_seating_allows(layout):
    # The buttons sit in the harness and band: relative to the section's rigid motion each
    # moves only within its holder's clearance, and the preload within a section is common.
    d = _don(layout, 3)
    zero = dict(d.values)
    for name in ("button_offset_u_m", "button_offset_v_m", "button_seat_depth_m"):
        zero[name] = [0.0] * len(layout.names)
    from twin.fmg.donning import realise

    rigid = realise(layout, zero, AXIS, LATERAL)
    offset = np.linalg.norm(d.pos_local - rigid.pos_local, axis=1)
    assert offset.max() < 2.2e-3
    assert np.abs(d.seat_depth_m).max() <= 0.8e-3
    for section in ("harness_back", "shoulder_strap", "arm_band"):
        p = d.preload_n[layout.indices(section)]
        assert np.allclose(p, p[0])


def test_record_replays_the_same_donning(layout, tmp_path):
    import json

    from twin.fmg.donning import load_donning_values, realise, spec_digest

    d = _don(layout, 8, session=3)
    rec = d.record()
    assert rec["spec_digest"] == spec_digest() and rec["session"] == 3
    path = tmp_path / "donning.json"
    path.write_text(json.dumps(rec))
    values, session = load_donning_values(path)
    again = realise(layout, values, AXIS, LATERAL, session=session)
    np.testing.assert_array_equal(again.pos_local, d.pos_local)
    np.testing.assert_array_equal(again.preload_n, d.preload_n)
    np.testing.assert_array_equal(again.seat_depth_m, d.seat_depth_m)
    assert session == 3


def test_bad_donning_records_are_refused(layout, tmp_path):
    import json

    from twin.errors import InputFormatError
    from twin.fmg.donning import load_donning_values, realise

    rec = _don(layout, 8).record()
    bad = dict(rec, values={**rec["values"], "band_rotation_rad": 1.0})  # 57 deg
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    values, _ = load_donning_values(path)
    with pytest.raises(InputFormatError, match=r"band_rotation_rad.*physical range"):
        realise(layout, values, AXIS, LATERAL, where=str(path))
    missing = {k: v for k, v in rec["values"].items() if k != "harness_tension"}
    with pytest.raises(InputFormatError, match=r"missing \['harness_tension'\]"):
        realise(layout, missing, AXIS, LATERAL)
    path.write_text(json.dumps(dict(rec, spec_digest="0" * 16)))
    with pytest.raises(InputFormatError, match="spec_digest"):
        load_donning_values(path)
    path.write_text("{not json")
    with pytest.raises(InputFormatError, match="cannot read"):
        load_donning_values(path)
