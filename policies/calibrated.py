"""Pause/resume whose margin follows the estimate's calibrated uncertainty (ISO/TS 15066).

The paper pauses within a fixed 150 mm "based on the accuracy of the model". This rule
keeps the 150 mm (the separation the task must hold: ``PAPER_CLEARANCE_M``) and adds what
a fixed margin leaves to luck, term by term of the protective separation distance

    S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r:

- Z_d, the human's position uncertainty: each arm capsule is inflated by the calibrated
  region of its joints (``Observation.arm_region_m``: balls that hold the true elbow and
  wrist with the checkpoint's stated probability, see :mod:`twin.estimation.calibration`);
- v_h (T_r + T_s), the human's approach: the capsules grow by the hand's estimated speed
  times the reaction plus the stopping time;
- v_r T_r + S_s, the robot's travel: the robot is taken as its swept volume along the
  path over the reaction plus the stopping time (``Observation.robot_ahead``, which the
  loop builds over the policy's look-ahead plus the robot's current stopping time);
- Z_r, the robot's position error, a few millimetres.

It pauses when the inflated arm comes within the clearance of that swept volume and
resumes, after a minimum dwell, once it is clear by a hysteresis band more.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from policies.base import Decision, Observation, PauseLatch, latch_decision
from policies.geometry import PAPER_CLEARANCE_M, arm_robot_clearance_m, region_inflation_m


@dataclass
class Calibrated:
    """Pause/resume on the estimated arm, inflated by its calibrated region.

    Args:
        clearance_m: the separation to hold between the inflated arm and the robot's swept
            volume (the paper's 150 mm).
        hysteresis_m: resume only once clear by this much more.
        min_dwell_s: stay paused at least this long.
        reaction_time_s: T_r: a control tick, the estimator's delay and the servo (s).
        min_hand_speed_mps: floor of the hand's approach speed (a still estimate does not
            prove a still hand).
        max_hand_speed_mps: cap of the estimated speed (the estimate's jitter is not motion).
        robot_uncertainty_m: Z_r.
        horizon_s: the look-ahead along the path before the stopping time is added (the
            reaction time: the robot moves on until the decision reaches it).
        region_scale: the calibrated region's radii are multiplied by this (1: the
            checkpoint's stated coverage; the knob ``twin trials frontier`` sweeps).
    """

    clearance_m: float = PAPER_CLEARANCE_M
    hysteresis_m: float = 0.030
    min_dwell_s: float = 0.5
    reaction_time_s: float = 0.05
    min_hand_speed_mps: float = 0.1
    max_hand_speed_mps: float = 1.5
    robot_uncertainty_m: float = 0.005
    horizon_s: float = 0.05
    region_scale: float = 1.0

    name: ClassVar[str] = "calibrated"
    uses_ground_truth: ClassVar[bool] = False
    uses_estimate: ClassVar[bool] = True

    def __post_init__(self) -> None:
        self._latch = PauseLatch()

    def reset(self) -> None:
        self._latch.reset()

    def inflation_m(self, obs: Observation) -> np.ndarray:
        """Growth (m) of the upper-arm, forearm and hand capsules: region + approach + Z_r.

        Raises:
            ValueError: the observation carries no region (``decide`` pauses instead).
        """
        if obs.arm_region_m is None:
            raise ValueError("the observation has no calibrated region")
        region = region_inflation_m(self.region_scale * np.asarray(obs.arm_region_m, float))
        speed = float(np.clip(obs.hand_speed_mps, self.min_hand_speed_mps, self.max_hand_speed_mps))
        approach = speed * (self.reaction_time_s + obs.stopping_time_s)
        return region + approach + self.robot_uncertainty_m

    def decide(self, obs: Observation) -> Decision:
        if obs.arm is None:
            return Decision.pause("no estimate")
        if obs.arm_region_m is None:
            return Decision.pause("no calibrated region: the checkpoint is not calibrated")
        clearance = arm_robot_clearance_m(obs.arm, obs.robot_ahead, self.inflation_m(obs))
        latch = self._latch.step(
            obs.t_s,
            clearance,
            self.clearance_m,
            self.clearance_m + self.hysteresis_m,
            self.min_dwell_s,
        )
        return latch_decision(latch, clearance, "inflated arm", "the sweep", " (inflated)")
