"""The policy interface: what a robot-side decision plug-in sees and what it returns.

A policy gets one :class:`Observation` per control tick (the arm it may use, the robot's
body and the path just ahead, speeds, whether the sensor stream is healthy) and returns a
:class:`Decision`. The loops own the fail-safe (``twin.hri.control.fail_safe``, used by the
trial loop and by hardware-in-the-loop replay alike): a policy that uses the estimate is
paused whenever the stream or the estimate is not sound, whatever it says.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import ClassVar, Protocol

import numpy as np

from policies.geometry import ArmPoints


class Action(StrEnum):
    GO = "go"
    PAUSE = "pause"
    SLOW = "slow"


@dataclass(frozen=True)
class Decision:
    """A policy's answer for one tick.

    Attributes:
        action: go, pause or slow.
        speed_scale: path speed for ``slow`` (0..1); 1 for go, 0 for pause.
        reason: a short human-readable why, for logs and recordings.
    """

    action: Action
    speed_scale: float = 1.0
    reason: str = ""

    @classmethod
    def go(cls, reason: str = "clear") -> Decision:
        return cls(Action.GO, 1.0, reason)

    @classmethod
    def pause(cls, reason: str) -> Decision:
        return cls(Action.PAUSE, 0.0, reason)


@dataclass(frozen=True)
class Observation:
    """What a policy sees at one control tick (world frame, metres, seconds).

    Attributes:
        t_s: trial time.
        arm: the arm the policy may use (the estimate, or the truth for the oracle); None
            when there is no valid estimate.
        arm_error_m: the estimate's expected error (the estimator's measured wrist RMSE);
            0 for the true pose.
        robot_now: robot capsule segments (K, 2, 3) at this instant.
        robot_ahead: robot capsule segments along the path just ahead (includes now).
        robot_speed_mps: end-effector speed.
        stopping_time_s: time the robot needs to stop from its current speed.
        sensor_ok: the FSR stream is delivering valid frames (no stall).
        arm_region_m: radii (m) of the balls around the elbow and the wrist that hold the
            true joints with the estimator's calibrated probability, (2,); zeros for the
            true pose, None when the estimator is not calibrated.
        hand_speed_mps: the wrist's speed, from the recent estimates (or the truth).
        hand_velocity_mps: the wrist's velocity (3,) behind that speed; None if unknown.
        path_phase: how far along its pick-and-place path the robot is (0 at the start, 1
            at the end).
        robot_qpos: the robot's commanded joint positions on its path now (7,), rad.
    """

    t_s: float
    arm: ArmPoints | None
    arm_error_m: float
    robot_now: np.ndarray
    robot_ahead: np.ndarray
    robot_speed_mps: float
    stopping_time_s: float
    sensor_ok: bool
    arm_region_m: np.ndarray | None = None
    hand_speed_mps: float = 0.0
    hand_velocity_mps: np.ndarray | None = None
    path_phase: float = 0.0
    robot_qpos: np.ndarray | None = None


class Policy(Protocol):
    """A robot-side decision plug-in. A new policy is one module in ``policies/``."""

    name: ClassVar[str]
    #: True: the loop gives the true arm pose (the oracle). False: the estimate.
    uses_ground_truth: ClassVar[bool]
    #: True: the loop pauses the robot when the estimate is missing (fail-safe).
    uses_estimate: ClassVar[bool]
    #: How far ahead along the path (s) the loop builds ``Observation.robot_ahead``.
    horizon_s: float

    def reset(self) -> None:
        """Forget state between trials."""

    def decide(self, obs: Observation) -> Decision:
        """The decision for this tick."""


class Latch(StrEnum):
    """Where a pause/resume rule stands after a tick (:class:`PauseLatch`)."""

    CLEAR = "clear"  # moving, and stays so
    PAUSE = "pause"  # paused at this tick
    HOLD = "hold"  # still paused (too close, or within the minimum dwell)
    RESUME = "resume"  # released at this tick


class PauseLatch:
    """The hysteresis every pause/resume rule needs: pause below one distance, resume only
    above a larger one and not before a minimum dwell since the pause."""

    def __init__(self) -> None:
        self.paused_at_s: float | None = None

    def reset(self) -> None:
        self.paused_at_s = None

    def step(
        self,
        t_s: float,
        clearance_m: float,
        pause_below_m: float,
        resume_above_m: float,
        min_dwell_s: float,
    ) -> Latch:
        """Advance by one tick at ``t_s`` with the rule's ``clearance_m``."""
        if self.paused_at_s is None:
            if clearance_m < pause_below_m:
                self.paused_at_s = t_s
                return Latch.PAUSE
            return Latch.CLEAR
        if t_s - self.paused_at_s >= min_dwell_s and clearance_m > resume_above_m:
            self.paused_at_s = None
            return Latch.RESUME
        return Latch.HOLD


def latch_decision(
    latch: Latch, clearance_m: float, subject: str, where: str, clear_note: str = ""
) -> Decision:
    """The decision a pause/resume rule's latch gives: pause or hold with the clearance of
    ``subject`` from ``where`` in the reason, else go ("clear by ...", plus ``clear_note``)."""
    mm = f"{clearance_m * 1000:.0f} mm"
    if latch is Latch.PAUSE:
        return Decision.pause(f"{subject} {mm} from {where}")
    if latch is Latch.HOLD:
        return Decision.pause(f"holding: {subject} {mm} from {where}")
    return Decision.go(f"clear by {mm}{clear_note}")
