"""FC-NN baseline (paper Sec. V-A): the window flattened to an n x H vector, then an MLP."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from twin.estimation.layers import mlp_head


@dataclass(frozen=True)
class Config:
    """Hidden widths and dropout."""

    hidden: tuple[int, ...] = (256, 64)
    dropout: float = 0.2


class Model(nn.Module):
    """(B, H, C) -> (B, 6)."""

    def __init__(self, n_channels: int, window: int, cfg: Config) -> None:
        super().__init__()
        self.mlp = mlp_head(n_channels * window, tuple(cfg.hidden), 6, cfg.dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, 6)."""
        return self.mlp(x.flatten(1))
