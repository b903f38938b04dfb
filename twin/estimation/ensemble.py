"""An ensemble of estimators: the mean of its members' estimates.

Members are whole checkpoints trained on the same data and split (so they share the frozen
normaliser, the window and the channels); the mean of their normalised outputs is then the
mean of their positions in metres. Two models that err differently average to a better
estimate (docs/results.md, Table I, "An ensemble").

Layout of an ensemble folder (``twin ensemble``)::

    DIR/ensemble.json      {"ensemble_version": 1, "members": ["members/NAME", ...]}
    DIR/members/NAME/      each member, a full checkpoint folder
    DIR/calibration.json   the ensemble's own regions (``twin calibrate``)
    DIR/model_card.md      the members and where they came from
"""

from __future__ import annotations

import torch
from torch import nn

ENSEMBLE_FILE = "ensemble.json"
ENSEMBLE_VERSION = 1
#: More members than this is not an ensemble anyone needs at 100 Hz.
MAX_MEMBERS = 16


class EnsembleModel(nn.Module):
    """The members' mean output.

    Args:
        members: the member models (same input and output shapes).
    """

    def __init__(self, members: list[nn.Module]) -> None:
        super().__init__()
        if not 2 <= len(members) <= MAX_MEMBERS:
            raise ValueError(f"an ensemble has 2..{MAX_MEMBERS} members, got {len(members)}")
        self.members = nn.ModuleList(members)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (B, H, C) -> the members' mean (B, 6)."""
        return torch.stack([m(x) for m in self.members]).mean(0)
