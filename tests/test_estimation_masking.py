"""Geometric masks: ratio and mean masked length over many draws, seeded."""

import itertools

import numpy as np
import pytest

from twin.estimation.masking import geometric_masks


def _runs(mask_1d: np.ndarray, value: bool) -> list[int]:
    """Lengths of complete runs of ``value`` (not touching either end of the window)."""
    m = mask_1d.astype(int)
    edges = np.flatnonzero(np.diff(m)) + 1
    bounds = np.r_[0, edges, len(m)]
    out = []
    for a, b in itertools.pairwise(bounds):
        if m[a] == value and a > 0 and b < len(m):
            out.append(b - a)
    return out


@pytest.mark.parametrize(("ratio", "mean_length"), [(0.15, 3.0), (0.3, 5.0)])
def test_ratio_and_mean_lengths(ratio, mean_length):
    masks = geometric_masks(np.random.default_rng(0), 400, 128, 32, ratio, mean_length)
    assert masks.shape == (400, 128, 32) and masks.dtype == bool
    assert abs(masks.mean() - ratio) < 0.01
    # Every position is masked at the same rate (no warm-up at the window's start).
    per_pos = masks.mean(axis=(0, 2))
    assert abs(per_pos[0] - ratio) < 0.03 and abs(per_pos[-1] - ratio) < 0.03
    flat = masks.transpose(0, 2, 1).reshape(-1, 128)
    masked = [r for row in flat[:3000] for r in _runs(row, True)]
    assert abs(np.mean(masked) - mean_length) < 0.1 * mean_length
    # Run lengths from the chain's exit rates (unbiased by the window's ends): a run of
    # a state ends with probability 1 / mean length at every step.
    now, nxt = masks[:, :-1], masks[:, 1:]
    masked_len = now.sum() / (now & ~nxt).sum()
    unmasked_len = (~now).sum() / (~now & nxt).sum()
    assert abs(masked_len - mean_length) < 0.05 * mean_length
    expected_unmasked = mean_length * (1 - ratio) / ratio
    assert abs(unmasked_len - expected_unmasked) < 0.05 * expected_unmasked


def test_channels_are_independent_and_seeded():
    a = geometric_masks(np.random.default_rng(1), 50, 128, 32)
    b = geometric_masks(np.random.default_rng(1), 50, 128, 32)
    np.testing.assert_array_equal(a, b)
    # Independent channels: hardly any two channels of a window share their mask.
    same = (a[:, :, 0] == a[:, :, 1]).all(axis=1).mean()
    assert same < 0.05
    with pytest.raises(ValueError, match="ratio"):
        geometric_masks(np.random.default_rng(0), 1, 8, 2, ratio=1.0)
