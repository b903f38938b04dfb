"""Ridge regression floor: the flattened window -> pose, solved in closed form.

The weights live in parameters (not trained by gradient) so that checkpoints, evaluation
and ONNX export treat it like any other model.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn


@dataclass(frozen=True)
class Config:
    """L2 penalty on the weights (inputs are normalised, so one scale fits all)."""

    alpha: float = 10.0


class Model(nn.Module):
    """(B, H, C) -> (B, 6) = flatten(x) @ W + b."""

    def __init__(self, n_channels: int, window: int, cfg: Config) -> None:
        super().__init__()
        self.alpha = cfg.alpha
        n = n_channels * window
        self.weight = nn.Parameter(torch.zeros(n, 6), requires_grad=False)
        self.bias = nn.Parameter(torch.zeros(6), requires_grad=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> (B, 6)."""
        return x.flatten(1) @ self.weight + self.bias

    def fit(self, batches: Iterable[tuple[np.ndarray, np.ndarray]]) -> None:
        """Solves min ||XW + b - Y||^2 + alpha ||W||^2 from (x, y) batches, in float64.

        Args:
            batches: (x (B, H, C), y (B, 6)) pairs covering the training windows once.
        """
        n = self.weight.shape[0]
        xtx = np.zeros((n + 1, n + 1))
        xty = np.zeros((n + 1, 6))
        for x, y in batches:
            a = np.concatenate([x.reshape(len(x), -1), np.ones((len(x), 1))], axis=1)
            a = a.astype(np.float64)
            xtx += a.T @ a
            xty += a.T @ y.astype(np.float64)
        reg = np.full(n + 1, self.alpha)
        reg[-1] = 0.0  # the bias is not penalised
        w = np.linalg.solve(xtx + np.diag(reg), xty)
        with torch.no_grad():
            self.weight.copy_(torch.from_numpy(w[:-1]).float())
            self.bias.copy_(torch.from_numpy(w[-1]).float())
