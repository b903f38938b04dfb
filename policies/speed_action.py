"""A path-speed scale in [0, 1] as a decision, and the policy whose scale is set from
outside each tick (the learning environment's action, :mod:`twin.env`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from policies.base import Action, Decision, Observation

#: A scale below this pauses the robot (a stop, with the task's braking); above ``GO_ABOVE``
#: it goes at the nominal speed; between, it slows to the scale.
PAUSE_BELOW = 0.05
GO_ABOVE = 0.95


def speed_decision(scale: float, why: str = "") -> Decision:
    """The decision for a path-speed scale (clipped to [0, 1]; non-finite pauses)."""
    if not np.isfinite(scale):
        return Decision.pause(f"{why}non-finite speed scale".strip())
    s = float(np.clip(scale, 0.0, 1.0))
    if s < PAUSE_BELOW:
        return Decision.pause(f"{why}speed {s:.2f}".strip())
    if s > GO_ABOVE:
        return Decision.go(f"{why}speed {s:.2f}".strip())
    return Decision(Action.SLOW, s, f"{why}speed {s:.2f}".strip())


def decision_scale(decision: Decision) -> float:
    """A decision as a path-speed scale: 0 for a pause, 1 for go, the scale when it slows
    (the inverse of :func:`speed_decision` up to its bands)."""
    if decision.action is Action.PAUSE:
        return 0.0
    if decision.action is Action.SLOW:
        return float(np.clip(decision.speed_scale, 0.0, 1.0))
    return 1.0


@dataclass
class ExternalSpeed:
    """A policy that applies the speed scale its owner sets before each tick.

    It uses the estimate (the fail-safe holds it like any estimator-driven policy); its
    look-ahead is the learned actor's, so the observation its owner builds is the one
    ``learned:DIR`` sees in a trial.
    """

    horizon_s: float = 0.5
    scale: float = 1.0

    name: ClassVar[str] = "external"
    uses_ground_truth: ClassVar[bool] = False
    uses_estimate: ClassVar[bool] = True

    def reset(self) -> None:
        self.scale = 1.0

    def decide(self, obs: Observation) -> Decision:
        return speed_decision(self.scale, "agent: ")
