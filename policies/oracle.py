"""The ceiling: the paper's pause/resume rule on the true arm pose."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from policies.pause_resume import PauseResume


@dataclass
class Oracle(PauseResume):
    """Pause/resume with the true pose: what a perfect estimator would achieve."""

    name: ClassVar[str] = "oracle"
    uses_ground_truth: ClassVar[bool] = True
    uses_estimate: ClassVar[bool] = False
