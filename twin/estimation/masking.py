"""Geometric noise masks for masked-reconstruction pretraining (Zerveas et al. 2021).

Per channel, masked and unmasked runs alternate as a two-state Markov chain: a masked run
ends with probability 1/lm (mean length ``lm``), an unmasked one with probability
``1/lm * r / (1 - r)``, so that on average a fraction ``r`` of the entries is masked and
masked segments are about ``lm`` long — as ``geom_noise_mask_single`` in mvts_transformer.
"""

from __future__ import annotations

import numpy as np


def geometric_masks(
    rng: np.random.Generator,
    batch: int,
    window: int,
    n_channels: int,
    ratio: float = 0.15,
    mean_length: float = 3.0,
) -> np.ndarray:
    """Boolean masks, True where an entry is masked (hidden from the model).

    Args:
        rng: the seeded generator.
        batch: number of windows.
        window: H.
        n_channels: channels, each masked independently.
        ratio: expected fraction of masked entries.
        mean_length: expected length of a masked run.

    Returns:
        (batch, window, n_channels) bool.
    """
    if not 0.0 < ratio < 1.0 or mean_length < 1.0:
        raise ValueError("ratio must lie in (0, 1) and mean_length be >= 1")
    p_end_masked = 1.0 / mean_length
    p_end_unmasked = p_end_masked * ratio / (1.0 - ratio)
    # Start from the chain's stationary distribution so every position has the same ratio.
    masked = rng.random((batch, n_channels)) < ratio
    out = np.empty((batch, window, n_channels), dtype=bool)
    flips = rng.random((window, batch, n_channels))
    for i in range(window):
        out[:, i] = masked
        p_flip = np.where(masked, p_end_masked, p_end_unmasked)
        masked = masked ^ (flips[i] < p_flip)
    return out
