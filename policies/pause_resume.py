"""The paper's rule: pause when the arm comes within 150 mm of the robot or its path just
ahead; resume when clear again, with hysteresis and a minimum dwell."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from policies.base import Decision, Observation, PauseLatch, latch_decision
from policies.geometry import PAPER_CLEARANCE_M, arm_robot_clearance_m, nearest_point_on_segments


@dataclass
class PauseResume:
    """Pause/resume on the estimated arm.

    Args:
        clearance_m: pause when the arm is closer than this to the robot or its path ahead
            (the paper's 150 mm, chosen from the estimator's accuracy).
        hysteresis_m: resume only once the arm is farther than the clearance plus this.
        min_dwell_s: stay paused at least this long once paused.
        horizon_s: how much of the path ahead counts as "the path".
        hand_approach: also grow the arm's capsules by the hand's approach speed times the
            reaction plus the stopping time (ISO/TS 15066's v_h (T_r + T_s)): a hand that
            comes faster than the robot can stop is met in time. v_h is the wrist velocity's
            component towards the nearest point of the robot's sweep (the full speed when
            the velocity is unknown): a hand moving along or away from the path adds
            nothing. Off for the paper's rule.
        reaction_time_s: T_r of that term (a tick, the servo).
    """

    clearance_m: float = PAPER_CLEARANCE_M
    hysteresis_m: float = 0.030
    min_dwell_s: float = 0.5
    horizon_s: float = 0.5
    hand_approach: bool = False
    reaction_time_s: float = 0.05

    name: ClassVar[str] = "pause_resume"
    uses_ground_truth: ClassVar[bool] = False
    uses_estimate: ClassVar[bool] = True

    def __post_init__(self) -> None:
        self._latch = PauseLatch()

    def reset(self) -> None:
        self._latch.reset()

    def decide(self, obs: Observation) -> Decision:
        if obs.arm is None:
            return Decision.pause("no estimate")
        inflate = None
        if self.hand_approach:
            v_h = approach_speed_mps(obs)
            inflate = np.full(3, v_h * (self.reaction_time_s + obs.stopping_time_s))
        clearance = arm_robot_clearance_m(obs.arm, obs.robot_ahead, inflate)
        latch = self._latch.step(
            obs.t_s,
            clearance,
            self.clearance_m,
            self.clearance_m + self.hysteresis_m,
            self.min_dwell_s,
        )
        return latch_decision(latch, clearance, "arm", "the path")


def approach_speed_mps(obs: Observation) -> float:
    """The wrist's speed towards the nearest point of the robot's sweep ahead (>= 0); the
    full speed when the observation has no velocity."""
    assert obs.arm is not None
    if obs.hand_velocity_mps is None:
        return obs.hand_speed_mps
    towards = nearest_point_on_segments(obs.arm.wrist_m, obs.robot_ahead) - obs.arm.wrist_m
    norm = float(np.linalg.norm(towards))
    if norm < 1e-9:
        return obs.hand_speed_mps
    return max(0.0, float(np.dot(obs.hand_velocity_mps, towards)) / norm)
