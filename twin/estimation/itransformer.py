"""iTransformer baseline (Liu et al. 2024): each channel's whole window is one token.

Attention then runs across the 32 FSRs instead of across time. The original's per-window
normalisation is left out: it would erase the static posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from twin.estimation.layers import EncoderLayer


@dataclass(frozen=True)
class Config:
    """Token width, heads, layers, FFN width, dropout."""

    d_model: int = 64
    n_heads: int = 4
    n_layers: int = 2
    d_ff: int = 128
    dropout: float = 0.1


class Model(nn.Module):
    """(B, H, C) -> (B, 6)."""

    def __init__(self, n_channels: int, window: int, cfg: Config) -> None:
        super().__init__()
        self.embed = nn.Linear(window, cfg.d_model)
        self.channel_id = nn.Parameter(torch.zeros(n_channels, cfg.d_model))
        self.layers = nn.Sequential(
            *(
                EncoderLayer(cfg.d_model, cfg.n_heads, cfg.d_ff, cfg.dropout)
                for _ in range(cfg.n_layers)
            )
        )
        self.out = nn.Linear(n_channels * cfg.d_model, 6)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, 6)."""
        tokens = self.embed(x.transpose(1, 2)) + self.channel_id  # (B, C, d)
        return self.out(self.layers(tokens).flatten(1))
