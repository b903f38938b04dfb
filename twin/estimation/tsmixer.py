"""TSMixer baseline (Chen et al. 2023): alternating time-mixing and feature-mixing MLPs.

Without the reversible instance normalisation of the original: removing each window's
mean would erase the static posture, which is most of what the pose depends on.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812


@dataclass(frozen=True)
class Config:
    """Blocks, feature-MLP width, temporal features of the head, dropout."""

    n_blocks: int = 2
    ff: int = 64
    k: int = 8
    dropout: float = 0.1


class MixerBlock(nn.Module):
    """x += MLP over time (per channel); x += MLP over channels (per time step)."""

    def __init__(self, n_channels: int, window: int, ff: int, dropout: float) -> None:
        super().__init__()
        self.norm_t = nn.LayerNorm(n_channels)
        self.time = nn.Linear(window, window)
        self.norm_f = nn.LayerNorm(n_channels)
        self.feat1 = nn.Linear(n_channels, ff)
        self.feat2 = nn.Linear(ff, n_channels)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, H, C)."""
        t = self.norm_t(x).transpose(1, 2)
        x = x + self.drop(F.relu(self.time(t))).transpose(1, 2)
        f = self.feat2(self.drop(F.relu(self.feat1(self.norm_f(x)))))
        return x + self.drop(f)


class Model(nn.Module):
    """(B, H, C) -> (B, 6): mixer blocks, a linear map over time (H -> k), then to the pose."""

    def __init__(self, n_channels: int, window: int, cfg: Config) -> None:
        super().__init__()
        self.blocks = nn.Sequential(
            *(MixerBlock(n_channels, window, cfg.ff, cfg.dropout) for _ in range(cfg.n_blocks))
        )
        self.temporal = nn.Linear(window, cfg.k)
        self.out = nn.Linear(n_channels * cfg.k, 6)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, 6)."""
        h = self.blocks(x).transpose(1, 2)  # (B, C, H)
        return self.out(self.temporal(h).flatten(1))
