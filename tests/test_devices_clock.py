"""ClockSync: device clock drift and offset from arrival times."""

import numpy as np
import pytest

from twin.devices.clock import ClockSync


def test_recovers_drift_offset_and_jitter():
    rng = np.random.default_rng(5)
    n = 6000  # 60 s at 100 Hz
    t_dev = np.arange(n) * 0.01
    drift_ppm = 3000.0  # an Uno's ceramic resonator is about +/-0.5 %
    t_host = 500.0 + t_dev / (1 + drift_ppm * 1e-6) + rng.uniform(0.0, 0.002, n)
    c = ClockSync()
    for i in range(0, n, 7):  # in blocks, as reads deliver them
        c.update(t_dev[i : i + 7], t_host[i : i + 7])
    out = c.to_dict()
    assert out["frames"] == n
    assert out["drift_ppm"] == pytest.approx(drift_ppm, abs=20)
    assert out["offset_s"] == pytest.approx(500.001, abs=0.0005)
    assert out["min_offset_s"] == pytest.approx(500.0 - 60 * 0.003, abs=0.01)
    assert 0.4 < out["jitter_ms"] < 0.8  # uniform(0, 2 ms) has sd 0.58 ms


def test_undefined_until_two_times_and_reset():
    c = ClockSync()
    assert c.to_dict()["drift_ppm"] is None
    c.update(np.array([1.0]), np.array([2.0]))
    assert c.to_dict()["drift_ppm"] is None and c.to_dict()["min_offset_s"] == 1.0
    c.update(np.array([2.0]), np.array([3.0]))
    assert c.to_dict()["drift_ppm"] == pytest.approx(0.0, abs=1e-6)
    c.reset()
    assert c.to_dict()["frames"] == 0
