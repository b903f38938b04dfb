"""Why a policy paused, and why it stayed paused: one trial's decisions over time.

Replays one trial of a batch (the same person, donning and noise as ``twin trials run
--seed S`` gives trial INDEX) and prints, every ``--every`` seconds, the action, the true
arm's clearance to the robot now and along its path ahead, the estimate's wrist error and
the policy's reason (which carries its own clearance, inflated or not). docs/results.md
(the trade-off section) reads a ``calibrated`` stall off it.

Run:  python benchmarks/trial_timeline.py --scenario blocking --index 1 \
          --policy calibrated:region_scale=0.1 [--seed 0] [--checkpoint default] [--every 1]
"""

from __future__ import annotations

import argparse

import numpy as np

from policies import make_policy
from twin.hri.batch import trial_seed
from twin.hri.sensing import estimate_stream_for
from twin.hri.trial import TrialConfig, TrialRunner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", required=True, help="blocking or natural")
    ap.add_argument("--index", type=int, required=True, help="trial number in the batch")
    ap.add_argument("--policy", required=True, help="a policy spec, as twin trials run takes")
    ap.add_argument("--seed", type=int, default=0, help="batch seed (as twin trials run)")
    ap.add_argument("--checkpoint", default="default", help="estimator checkpoint")
    ap.add_argument("--every", type=float, default=1.0, help="seconds between printed ticks")
    args = ap.parse_args()

    config = TrialConfig(
        args.scenario, args.index, trial_seed(args.seed, args.scenario, args.index), args.policy
    )
    runner = TrialRunner()
    motion, description = runner.motion_for(config)
    policy = make_policy(args.policy)
    stream = (
        estimate_stream_for(motion, config.seed, args.checkpoint) if policy.uses_estimate else None
    )
    result = runner.run(config, motion, stream, policy, description)
    log, score = result.log, result.score
    print(
        f"{config.trial_id}: {description}; {score.outcome}, paused {score.time_paused_s:.1f} s, "
        f"{score.spurious_stop_s:.1f} s of it with the true arm clearly clear"
    )
    print("t (s) | action | true clearance now / ahead (mm) | wrist error (mm) | reason")
    dt = float(np.median(np.diff(log.t_s)))
    for k in range(0, len(log.t_s), max(1, round(args.every / dt))):
        error = np.linalg.norm(log.est_wrist_m[k] - log.true_wrist_m[k]) * 1000.0
        print(
            f"{log.t_s[k]:5.1f} | {log.action[k]:5s} | {log.true_clearance_now_m[k] * 1000:6.0f} / "
            f"{log.true_clearance_ahead_m[k] * 1000:6.0f} | {error:5.0f} | {log.reason[k]}"
        )


if __name__ == "__main__":
    main()
