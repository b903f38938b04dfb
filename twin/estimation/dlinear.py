"""DLinear baseline (Zeng et al. 2023) adapted from forecasting to regression.

The window is split into a moving-average trend and the remainder; each part goes through
a linear map over time shared by the channels (H -> k), and the (C x 2k) features go
through one linear map to the pose. No per-window mean removal (the level is the posture).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812


@dataclass(frozen=True)
class Config:
    """Moving-average kernel (odd) and temporal features per part."""

    kernel: int = 25
    k: int = 8


class Model(nn.Module):
    """(B, H, C) -> (B, 6)."""

    def __init__(self, n_channels: int, window: int, cfg: Config) -> None:
        super().__init__()
        if cfg.kernel % 2 == 0:
            raise ValueError("DLinear's moving-average kernel must be odd")
        self.kernel = cfg.kernel
        self.trend = nn.Linear(window, cfg.k)
        self.seasonal = nn.Linear(window, cfg.k)
        self.out = nn.Linear(n_channels * 2 * cfg.k, 6)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, 6)."""
        xt = x.transpose(1, 2)  # (B, C, H)
        pad = self.kernel // 2
        # Replicate the ends, as DLinear's series_decomp does.
        padded = F.pad(xt, (pad, pad), mode="replicate")
        trend = F.avg_pool1d(padded, self.kernel, stride=1)
        feats = torch.cat([self.trend(trend), self.seasonal(xt - trend)], dim=2)
        return self.out(feats.flatten(1))
