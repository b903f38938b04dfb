"""Ground truth and scoring of one trial, from its per-tick log.

Definitions (all on the true arm, the same capsule model the policies use):

- hazard tick: the true arm is within ``CLEARANCE_M`` (150 mm) of the robot's body or of
  where the robot's nominal path takes it within the next ``GT_HORIZON_S`` (0.5 s).
- stop needed: the trial holds a hazard episode of at least ``MIN_HAZARD_S`` (0.1 s).
- missed stop (the paper's "false positive", a failure to stop): the true arm was within
  150 mm of the robot's body at one tick and, at the next, the policy still let the robot
  move (no stop commanded, path speed above ``MOVING_SPEED``); or the robot touched the arm
  while moving. A robot that is braking on a stop it was given is not a miss: the braking
  distance is the rule's business (its look-ahead), not the estimator's.
- unnecessary stop (the paper's "false negative"): the robot stands still for at least
  ``MIN_SPURIOUS_STOP_S`` (0.3 s, summed) at ticks where the true arm is clearly out of the
  way - more than ``CLEAR_MARGIN_M`` (50 mm) beyond the clearance, and no hazard within
  ``HAZARD_MARGIN_S`` (0.5 s) before or after. The margins leave a policy room for the
  hysteresis and dwell any pause/resume rule needs.
- success: neither. One outcome per trial, in that order of precedence.

Beside the verdict, :func:`estimate_rmse_mm` gives the estimator's error in the trial: the
elbow's and wrist's RMS distance from the true joints over the ticks after the pre-roll
that had an estimate, and over those where the true arm was within ``NEAR_M`` of the
robot (the ticks whose decisions the outcome turns on).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies.geometry import PAPER_CLEARANCE_M

#: The hazard distance trials are scored against: the paper's margin.
CLEARANCE_M = PAPER_CLEARANCE_M
GT_HORIZON_S = 0.5
MIN_HAZARD_S = 0.10
MOVING_SPEED = 0.05
MIN_SPURIOUS_STOP_S = 0.30
HAZARD_MARGIN_S = 0.50
CLEAR_MARGIN_M = 0.050
#: Estimate errors "near" the robot: ticks with the true arm within twice the clearance.
NEAR_M = 2 * CLEARANCE_M

OUTCOMES = ("success", "missed_stop", "unnecessary_stop")
#: The paper's Table IV names for the same outcomes.
PAPER_NAMES = {
    "success": "success",
    "missed_stop": "false_positive",
    "unnecessary_stop": "false_negative",
}


@dataclass(frozen=True)
class TrialScore:
    """The verdict on one trial and the facts behind it."""

    outcome: str
    stop_needed: bool
    hazard_s: float
    missed_ticks: int
    spurious_stop_s: float
    contacts: int
    moving_contacts: int
    min_true_distance_mm: float
    time_paused_s: float

    def as_dict(self) -> dict:
        return {
            "outcome": self.outcome,
            "paper_outcome": PAPER_NAMES[self.outcome],
            "stop_needed": self.stop_needed,
            "hazard_s": round(self.hazard_s, 3),
            "missed_ticks": self.missed_ticks,
            "spurious_stop_s": round(self.spurious_stop_s, 3),
            "contacts": self.contacts,
            "moving_contacts": self.moving_contacts,
            "min_true_distance_mm": round(self.min_true_distance_mm, 1),
            "time_paused_s": round(self.time_paused_s, 3),
        }


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def _dilate(mask: np.ndarray, ticks: int) -> np.ndarray:
    if ticks <= 0 or not mask.any():
        return mask.copy()
    kernel = np.ones(2 * ticks + 1)
    return np.convolve(mask.astype(float), kernel, mode="same") > 0


def score_trial(
    dt_s: float,
    true_clearance_now_m: np.ndarray,
    true_clearance_ahead_m: np.ndarray,
    path_speed: np.ndarray,
    stop_commanded: np.ndarray,
    contact_count: np.ndarray,
    mesh_distance_m: np.ndarray,
) -> TrialScore:
    """Score one trial from per-tick arrays (ticks after the pre-roll).

    Args:
        dt_s: control tick (s).
        true_clearance_now_m: true arm to the robot's body now (capsules).
        true_clearance_ahead_m: true arm to the robot's body or its path over the next
            ``GT_HORIZON_S``.
        path_speed: ds/dt of the robot's path (0 stopped .. 1 nominal).
        stop_commanded: the decision at each tick was a pause (policy or fail-safe).
        contact_count: human-robot contacts per tick (exact geometry).
        mesh_distance_m: exact minimum human-robot distance per tick (meshes).
    """
    hazard = true_clearance_ahead_m < CLEARANCE_M
    touching = contact_count > 0
    # A contact always means a stop was needed, however brief the hazard.
    stop_needed = _longest_run(hazard) * dt_s >= MIN_HAZARD_S - 1e-9 or bool(touching.any())
    moving = path_speed > MOVING_SPEED
    # The decision at tick t sees the state after tick t-1.
    close_before = np.concatenate([[False], true_clearance_now_m[:-1] < CLEARANCE_M])
    let_go = moving & ~stop_commanded
    missed = (let_go & close_before if stop_needed else np.zeros_like(moving)) | (moving & touching)
    stopped = ~moving
    near_hazard = _dilate(hazard, round(HAZARD_MARGIN_S / dt_s))
    clearly_clear = true_clearance_ahead_m > CLEARANCE_M + CLEAR_MARGIN_M
    spurious_s = float(np.sum(stopped & clearly_clear & ~near_hazard)) * dt_s
    if missed.any():
        outcome = "missed_stop"
    elif spurious_s >= MIN_SPURIOUS_STOP_S - 1e-9:
        outcome = "unnecessary_stop"
    else:
        outcome = "success"
    return TrialScore(
        outcome=outcome,
        stop_needed=bool(stop_needed),
        hazard_s=float(hazard.sum()) * dt_s,
        missed_ticks=int(missed.sum()),
        spurious_stop_s=spurious_s,
        contacts=int(touching.sum()),
        moving_contacts=int((touching & moving).sum()),
        min_true_distance_mm=float(mesh_distance_m.min()) * 1000.0
        if len(mesh_distance_m)
        else float("inf"),
        time_paused_s=float(stopped.sum()) * dt_s,
    )


def estimate_near_ticks(
    live: np.ndarray,
    est_elbow_m: np.ndarray,
    est_wrist_m: np.ndarray,
    true_clearance_now_m: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(ticks with an estimate, those of them with the true arm within :data:`NEAR_M`).

    Args:
        live: ticks after the pre-roll.
        est_elbow_m, est_wrist_m: (T, 3) estimates, NaN where there was none.
        true_clearance_now_m: true arm to the robot's body (capsules).
    """
    finite = np.isfinite(est_wrist_m).all(axis=1) & np.isfinite(est_elbow_m).all(axis=1)
    has_estimate = live & finite
    return has_estimate, has_estimate & (true_clearance_now_m < NEAR_M)


def estimate_rmse_mm(
    live: np.ndarray,
    true_elbow_m: np.ndarray,
    true_wrist_m: np.ndarray,
    est_elbow_m: np.ndarray,
    est_wrist_m: np.ndarray,
    true_clearance_now_m: np.ndarray,
) -> dict[str, float | None]:
    """The estimator's RMS error in one trial (mm), from per-tick arrays.

    Args:
        live: ticks after the pre-roll.
        true_elbow_m, true_wrist_m, est_elbow_m, est_wrist_m: (T, 3) joints in the world
            frame; the estimates placed at the nominal shoulder, as the policies see them
            (the true shoulder's girdle motion is part of their error), NaN where there
            was none.
        true_clearance_now_m: true arm to the robot's body (capsules).

    Returns:
        ``elbow_estimate_rmse_mm``, ``wrist_estimate_rmse_mm`` over the live ticks with an
        estimate, ``elbow_estimate_rmse_near_mm``, ``wrist_estimate_rmse_near_mm`` over
        those within :data:`NEAR_M`; None where no tick qualifies (a policy without an
        estimate, an arm that never came near).
    """
    has_estimate, near = estimate_near_ticks(live, est_elbow_m, est_wrist_m, true_clearance_now_m)
    out: dict[str, float | None] = {}
    for suffix, mask in (("", has_estimate), ("_near", near)):
        for joint, est, true in (
            ("elbow", est_elbow_m, true_elbow_m),
            ("wrist", est_wrist_m, true_wrist_m),
        ):
            err = np.linalg.norm(est[mask] - true[mask], axis=1)
            value = float(np.sqrt(np.mean(err**2))) * 1000.0 if len(err) else None
            out[f"{joint}_estimate_rmse{suffix}_mm"] = None if value is None else round(value, 1)
    return out
