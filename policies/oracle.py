"""The ceiling: the paper's pause/resume rule on the true arm pose, with the hand's approach
over the robot's stopping time (a true pose has no uncertainty, but a fast hand still
outruns a braking robot)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from policies.pause_resume import PauseResume


@dataclass
class Oracle(PauseResume):
    """Pause/resume with the true pose: what a perfect estimator would achieve."""

    hand_approach: bool = True

    name: ClassVar[str] = "oracle"
    uses_ground_truth: ClassVar[bool] = True
    uses_estimate: ClassVar[bool] = False
