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


def test_hysteresis_band_within_datasheet():
    t = np.arange(2000) * 0.01
    ramp = np.r_[np.linspace(0, 4.4, 1000), np.linspace(4.4, 0, 1000)][:, None]
    out = fsr.play_operator(ramp, 0.5 * fsr.HYSTERESIS_FS * fsr.FULL_SCALE_N)
    up, down = out[500, 0], out[1499, 0]
    assert abs(ramp[500, 0] - ramp[1499, 0]) < 0.01
    band = (down - up) / fsr.FULL_SCALE_N
    assert 0.02 < band < 0.045
    assert t.shape == (2000,)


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
