"""The floor: never stops."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from policies.base import Decision, Observation


@dataclass
class NoStop:
    """Always go: every stop that was needed is missed."""

    horizon_s: float = 0.0

    name: ClassVar[str] = "none"
    uses_ground_truth: ClassVar[bool] = False
    uses_estimate: ClassVar[bool] = False

    def reset(self) -> None:
        pass

    def decide(self, obs: Observation) -> Decision:
        return Decision.go("never stops")
