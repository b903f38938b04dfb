"""1DCNN baseline (Kiranyaz et al. 2021): temporal convolutions, pooled, then an MLP."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class Config:
    """Channels per conv layer, kernel size, dropout."""

    channels: tuple[int, ...] = (64, 64, 64)
    kernel: int = 5
    dropout: float = 0.2


class Model(nn.Module):
    """(B, H, C) -> (B, 6). Strided convs; mean + last-step pooling over time.

    Mean pooling carries the static posture, the last step the most recent change.
    """

    def __init__(self, n_channels: int, window: int, cfg: Config) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = n_channels
        for i, c in enumerate(cfg.channels):
            stride = 1 if i == 0 else 2
            layers += [nn.Conv1d(c_in, c, cfg.kernel, stride, cfg.kernel // 2), nn.ReLU()]
            c_in = c
        self.convs = nn.Sequential(*layers)
        self.head = nn.Sequential(
            nn.Linear(2 * c_in, 32), nn.ReLU(), nn.Dropout(cfg.dropout), nn.Linear(32, 6)
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, 6)."""
        h = self.convs(x.transpose(1, 2))  # (B, c, H')
        return self.head(torch.cat([h.mean(dim=2), h[:, :, -1]], dim=1))
