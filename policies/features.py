"""The policy-side observation as a flat vector: what the learning environment
(:mod:`twin.env`) gives an agent and what the ``learned`` policy computes from the same
:class:`~policies.base.Observation` in trials and replay alike.

Every entry comes from the observation a hand-written rule sees (the estimate, never the
truth, for a policy that uses the estimate): the arm relative to the shoulder, its region
and speed, the stream's health, the robot's joints, path phase, speed and stopping time,
and the arm-robot clearances now and along the path ahead (the arm's capsules inflated by
the region where there is one).
"""

from __future__ import annotations

import numpy as np

from policies.base import Observation
from policies.geometry import arm_robot_clearance_m, region_inflation_m

#: Clearances are clipped to this range (m); "no arm" reads as the far end.
CLEARANCE_RANGE_M = (-0.5, 2.0)
#: Every entry is clipped to +- this (the observation space's bounds; clearances have
#: their own tighter range).
FEATURE_BOUND = 10.0
#: The Panda's joints.
N_ROBOT_JOINTS = 7

#: The vector's entries, in order.
FEATURES: tuple[str, ...] = (
    "elbow_rel_shoulder_x_m",
    "elbow_rel_shoulder_y_m",
    "elbow_rel_shoulder_z_m",
    "wrist_rel_shoulder_x_m",
    "wrist_rel_shoulder_y_m",
    "wrist_rel_shoulder_z_m",
    "arm_known",
    "elbow_region_m",
    "wrist_region_m",
    "sensor_ok",
    "hand_speed_mps",
    *(f"robot_q{j + 1}_rad" for j in range(N_ROBOT_JOINTS)),
    "path_phase",
    "robot_speed_mps",
    "stopping_time_s",
    "clearance_now_m",
    "clearance_ahead_m",
)
N_FEATURES = len(FEATURES)


def observation_features(obs: Observation) -> np.ndarray:
    """The observation as a float32 vector of :data:`FEATURES` (all finite, within
    +- :data:`FEATURE_BOUND`)."""
    out = np.zeros(N_FEATURES, dtype=np.float32)
    lo, hi = CLEARANCE_RANGE_M
    now = ahead = hi
    arm = obs.arm
    known = arm is not None and np.isfinite(arm.elbow_m).all() and np.isfinite(arm.wrist_m).all()
    region = obs.arm_region_m
    if known and arm is not None:
        out[0:3] = arm.elbow_m - arm.shoulder_m
        out[3:6] = arm.wrist_m - arm.shoulder_m
        out[6] = 1.0
        inflate = None if region is None else region_inflation_m(region)
        now = float(np.clip(arm_robot_clearance_m(arm, obs.robot_now, inflate), lo, hi))
        ahead = float(np.clip(arm_robot_clearance_m(arm, obs.robot_ahead, inflate), lo, hi))
    if region is not None:
        out[7:9] = region
    out[9] = float(obs.sensor_ok)
    out[10] = obs.hand_speed_mps
    if obs.robot_qpos is not None:
        out[11 : 11 + N_ROBOT_JOINTS] = obs.robot_qpos[:N_ROBOT_JOINTS]
    k = 11 + N_ROBOT_JOINTS
    out[k] = obs.path_phase
    out[k + 1] = obs.robot_speed_mps
    out[k + 2] = obs.stopping_time_s
    out[k + 3] = now
    out[k + 4] = ahead
    np.clip(out, -FEATURE_BOUND, FEATURE_BOUND, out=out)
    return out
