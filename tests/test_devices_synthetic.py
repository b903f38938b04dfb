"""The test-pattern generator: deterministic, seeded, in the 10-bit range."""

import numpy as np

from twin.devices.synthetic import TestPatternGenerator


def test_blocks_are_consistent_and_seeded():
    g = TestPatternGenerator(seed=3)
    whole = g.counts(0, 500)
    parts = np.concatenate([g.counts(0, 123), g.counts(123, 377)])
    assert np.array_equal(whole, parts)
    assert np.array_equal(whole, TestPatternGenerator(seed=3).counts(0, 500))
    assert not np.array_equal(whole, TestPatternGenerator(seed=4).counts(0, 500))
    assert whole.dtype == np.uint16 and whole.shape == (500, 32)
    assert whole.max() <= 1023


def test_channels_vary_over_time_and_differ_from_each_other():
    c = TestPatternGenerator(seed=0).counts(0, 1000).astype(float)
    assert (c.std(axis=0) > 10).all()
    assert np.corrcoef(c.T)[np.triu_indices(32, 1)].max() < 0.999
