"""Is the estimate in the trials displaced towards the robot or away from it?

Replays trials 0 .. N-1 of a batch (the same people, donnings and noise as ``twin trials
run --seed S`` gives) with one checkpoint and reports, over the live ticks where the true
arm is within 300 mm of the robot (the ticks the trials' ``..._near_mm`` errors pool), each
joint's estimate error split into its component along the horizontal line from the
shoulder to the robot's base (positive: the estimate is nearer the robot than the arm, a
margin the fixed-clearance rule stops early on) and its reach (estimate's distance from the
shoulder minus the arm's; negative: the estimate falls short of a reach). Also the trials'
outcomes. docs/results.md (Table I, the head-dropout diagnostic) reads why a lower RMSE
gave ``pause_resume`` more missed stops off it.

Run:  python benchmarks/trial_estimate_bias.py --checkpoint default --scenario blocking \
          --trials 60 [--seed 0] [--policy pause_resume]
"""

from __future__ import annotations

import argparse
import collections
import json

import numpy as np

from policies import make_policy
from twin.hri.batch import BatchSpec
from twin.hri.scoring import estimate_near_ticks
from twin.hri.sensing import estimate_stream_for
from twin.hri.trial import TrialRunner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", required=True, help="estimator checkpoint")
    ap.add_argument("--scenario", required=True, help="blocking or natural")
    ap.add_argument("--trials", type=int, default=60, help="trials 0 .. N-1 of the batch")
    ap.add_argument("--seed", type=int, default=0, help="batch seed (as twin trials run)")
    ap.add_argument("--policy", default="pause_resume", help="a policy that reads the estimate")
    args = ap.parse_args()

    if not make_policy(args.policy).uses_estimate:
        ap.error(f"--policy {args.policy} reads no estimate")
    runner = TrialRunner()
    shoulder = runner.nominal_shoulder_m
    to_robot = runner.ws.robot_base_pos() - shoulder
    to_robot[2] = 0.0
    to_robot /= np.linalg.norm(to_robot)
    along: dict[str, list[np.ndarray]] = {"elbow": [], "wrist": []}
    reach: dict[str, list[np.ndarray]] = {"elbow": [], "wrist": []}
    outcomes: collections.Counter[str] = collections.Counter()
    spurious_s = []
    batch = BatchSpec(args.scenario, args.trials, args.policy, args.seed, args.checkpoint)
    for config in batch.configs():
        motion, description = runner.motion_for(config)
        stream = estimate_stream_for(motion, config.seed, args.checkpoint)
        result = runner.run(config, motion, stream, make_policy(args.policy), description)
        log = result.log
        outcomes[result.score.outcome] += 1
        spurious_s.append(result.score.spurious_stop_s)
        est = {"elbow": np.asarray(log.est_elbow_m), "wrist": np.asarray(log.est_wrist_m)}
        true = {"elbow": np.asarray(log.true_elbow_m), "wrist": np.asarray(log.true_wrist_m)}
        _, near = estimate_near_ticks(
            ~np.asarray(log.in_preroll, dtype=bool),
            est["elbow"],
            est["wrist"],
            np.asarray(log.true_clearance_now_m),
        )
        for joint in ("elbow", "wrist"):
            e, t = est[joint][near], true[joint][near]
            along[joint].append((e - t) @ to_robot)
            reach[joint].append(
                np.linalg.norm(e - shoulder, axis=1) - np.linalg.norm(t - shoulder, axis=1)
            )
    out: dict[str, object] = {
        "checkpoint": args.checkpoint,
        "scenario": args.scenario,
        "trials": args.trials,
        "seed": args.seed,
        "policy": args.policy,
        "outcomes": dict(outcomes),
        "mean_spurious_stop_s": round(float(np.mean(spurious_s)), 3),
    }
    for joint in ("elbow", "wrist"):
        a, r = np.concatenate(along[joint]) * 1e3, np.concatenate(reach[joint]) * 1e3
        out[joint] = {
            "near_ticks": len(a),
            "towards_robot_mean_mm": round(float(a.mean()), 1),
            "towards_robot_sd_mm": round(float(a.std()), 1),
            "nearer_robot_share": round(float((a > 0).mean()), 3),
            "reach_mean_mm": round(float(r.mean()), 1),
        }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
