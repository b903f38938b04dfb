"""The environment's reward: task progress minus penalties for what the trial scoring
counts against a policy (:mod:`twin.hri.scoring`), per control tick, weights in one
declared config."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from twin.hri.scoring import CLEAR_MARGIN_M, CLEARANCE_M, MOVING_SPEED


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward terms.

    Attributes:
        progress: reward for the whole path (paid in proportion to the path time gained).
        missed_stop: penalty per tick at which the true arm is within the clearance of the
            robot's body and the robot moves (the scoring's missed-stop tick).
        moving_contact: penalty per tick of contact while the robot moves.
        idle_per_s: penalty per second of standing still while the true arm is clearly out
            of the way (farther than the clearance plus the scoring's clear margin from the
            robot and its path ahead: the scoring's unnecessary stop).
    """

    progress: float = 10.0
    missed_stop: float = 2.0
    moving_contact: float = 5.0
    idle_per_s: float = 1.0

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def tick_reward(
    config: RewardConfig,
    path_gain: float,
    clearance_now_m: float,
    clearance_ahead_m: float,
    path_speed: float,
    contacts: int,
    dt_s: float,
) -> float:
    """One tick's reward.

    Args:
        config: the weights.
        path_gain: path time gained over the tick as a share of the whole path.
        clearance_now_m: the true arm's clearance to the robot's body after the tick.
        clearance_ahead_m: ... to the robot and its nominal path over the scoring horizon.
        path_speed: the path speed after the tick (1 = nominal).
        contacts: robot-arm contacts after the tick.
        dt_s: the tick's length.
    """
    moving = path_speed > MOVING_SPEED
    r = config.progress * path_gain
    if moving and clearance_now_m < CLEARANCE_M:
        r -= config.missed_stop
    if moving and contacts > 0:
        r -= config.moving_contact
    if not moving and clearance_ahead_m > CLEARANCE_M + CLEAR_MARGIN_M:
        r -= config.idle_per_s * dt_s
    return r
