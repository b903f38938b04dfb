"""FSR transduction: A301 conductance, the 150 kOhm divider and the 10-bit ADC."""

import numpy as np

from twin.fmg import fsr


def test_counts_rise_monotonically_with_force():
    force = np.linspace(0.0, 30.0, 3001)
    c = fsr.static_counts(force).astype(int)
    assert c[0] == 0  # unloaded FSR: > 5 MOhm, divider output ~0 V
    assert np.all(np.diff(c) >= 0)
    assert c[-1] > c[len(c) // 30] > 0
    v = fsr.divider_v(fsr.conductance_s(force))
    assert np.all(np.diff(v) > 0)  # strictly, before quantisation


def test_divider_and_adc_ranges():
    assert fsr.static_counts(np.array([1e6]))[0] <= 1023
    # Half of the supply at R_fsr = R_fixed.
    assert abs(fsr.divider_v(1.0 / fsr.R_FIXED_OHM) - 2.5) < 1e-9
    assert fsr.adc_counts(np.array([-1.0, 5.0, 2.5])).tolist() == [0, 1023, 512]


def _loop_width_n(amplitude_n: float, n: int = 1000) -> float:
    """Unloading minus loading reading at mid-excursion of a 0 -> A -> 0 triangle."""
    ramp = np.r_[np.linspace(0, amplitude_n, n), np.linspace(amplitude_n, 0, n)][:, None]
    out = fsr.hysteresis(ramp)
    return float(out[3 * n // 2 - 1, 0] - out[n // 2, 0])


def test_hysteresis_loop_within_datasheet_and_scales_with_excursion():
    full = _loop_width_n(fsr.FULL_SCALE_N) / fsr.FULL_SCALE_N
    assert 0.01 < full < 0.045  # datasheet: < 4.5 % FS over the full range
    widths = [_loop_width_n(a) for a in (0.25, 1.0, 4.0)]
    assert 0 < widths[0] < widths[1] < widths[2]
    # Proportional to the excursion (not a fixed band): loop per newton of excursion within
    # 25 % across a 16-fold range of excursions.
    per_n = np.array(widths) / np.array([0.25, 1.0, 4.0])
    assert per_n.max() < 1.25 * per_n.min()


def test_small_reversals_survive_hysteresis():
    # A 0.1 N wiggle around 1 N (the old fixed 0.09 N dead band erased it entirely).
    t = np.arange(4000)
    x = (1.0 + 0.05 * np.sin(2 * np.pi * t / 400))[:, None]
    out = fsr.hysteresis(x)[1000:, 0]
    assert np.ptp(out) > 0.8 * np.ptp(x[1000:, 0])


def test_hysteresis_is_rate_independent():
    path = np.r_[np.linspace(0, 3, 50), np.linspace(3, 1, 30)[1:], np.linspace(1, 2.5, 40)[1:]]
    # The same path ten times slower (every original sample kept, nine more between each).
    slow = np.interp(np.arange(0, len(path) - 1 + 1e-9, 0.1), np.arange(len(path)), path)
    fast_out = fsr.hysteresis(path[:, None])[:, 0]
    slow_out = fsr.hysteresis(slow[:, None])[:, 0]
    np.testing.assert_allclose(slow_out[::10], fast_out, atol=1e-12)
    assert np.ptp(fast_out - path) > 0.0  # it does lag


def test_creep_under_constant_load_below_5_percent_per_decade():
    t = np.arange(100_000) * 0.01  # 1000 s
    f = np.full((len(t), 1), 2.0)
    out = fsr.creep(f, t)[:, 0]
    at = {s: out[int(s * 100) - 1] for s in (10, 100, 1000)}
    for a, b in ((10, 100), (100, 1000)):
        growth = (at[b] - at[a]) / 2.0
        assert 0.0 < growth < 0.05


def test_part_to_part_gain_and_noise_free_read_out():
    sensors = fsr.FsrArray.from_seed(3)
    assert sensors.part_gain.shape == (32,)
    assert 0.05 < np.std(np.log(sensors.part_gain)) < 0.3
    force = np.tile(np.linspace(0.2, 6.0, 32), (50, 1))
    t = np.arange(50) * 0.01
    c0 = sensors.counts(force, t, np.zeros(50), None)
    c1 = sensors.counts(force, t, np.zeros(50), None)
    assert c0.dtype == np.uint16 and np.array_equal(c0, c1)
    noisy = sensors.counts(force, t, np.zeros(50), np.random.default_rng(0))
    assert 0 < np.abs(noisy.astype(int) - c0).mean() < 10
    warm = sensors.counts(force, t, np.full(50, 6.0), None)
    assert (warm.astype(int) >= c0.astype(int)).all() and (warm > c0).any()
