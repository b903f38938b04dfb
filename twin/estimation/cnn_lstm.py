"""CNN-LSTM baseline (Sainath et al. 2015): temporal convolutions feeding an LSTM."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class Config:
    """Conv channels, kernel, LSTM width and layers, dropout."""

    conv_channels: int = 64
    kernel: int = 5
    hidden: int = 64
    lstm_layers: int = 1
    dropout: float = 0.2


class Model(nn.Module):
    """(B, H, C) -> (B, 6) from the LSTM's last hidden state."""

    def __init__(self, n_channels: int, window: int, cfg: Config) -> None:
        super().__init__()
        c = cfg.conv_channels
        self.convs = nn.Sequential(
            nn.Conv1d(n_channels, c, cfg.kernel, padding=cfg.kernel // 2),
            nn.ReLU(),
            nn.Conv1d(c, c, cfg.kernel, padding=cfg.kernel // 2),
            nn.ReLU(),
        )
        self.lstm = nn.LSTM(c, cfg.hidden, cfg.lstm_layers, batch_first=True)
        self.head = nn.Sequential(nn.Dropout(cfg.dropout), nn.Linear(cfg.hidden, 6))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, 6)."""
        h = self.convs(x.transpose(1, 2)).transpose(1, 2)  # (B, H, c)
        out, _ = self.lstm(h)
        return self.head(out[:, -1])
