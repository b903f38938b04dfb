"""Soak: N trials with recordings in one worker; the worker's memory stays flat.

Runs ``twin trials run --rerun`` in-process (the same ``run_batch`` and recorder), with one
worker or more, and samples the resident memory of the largest worker process after every
trial. Prints
the RSS after trial 10, at the end and the largest seen, and whether the end and the
largest are within +10 % of trial 10's (the goal of issue 20). Recording workers are
replaced every ``RECORDING_WORKER_TASKS`` trials (rerun-sdk keeps about 6 MB per recording
stream for the life of a process), so the figure measures that recycling.

    python benchmarks/soak.py --trials 1000 --policy oracle --workers 2 --out /tmp/soak

Figures: BENCHMARKS.md ``## Soak``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path

import psutil

from twin.hri.batch import RECORDING_WORKER_TASKS, BatchSpec, run_batch
from twin.record.trial import record_trial

GOAL = 1.10


def worker_rss_mb() -> float:
    """RSS (MB) of the largest child process: the pool worker (the others are tiny helpers)."""
    rss = []
    for child in psutil.Process(os.getpid()).children(recursive=True):
        try:
            rss.append(child.memory_info().rss)
        except psutil.NoSuchProcess:
            continue
    return max(rss, default=0) / 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--scenario", default="blocking")
    parser.add_argument("--policy", default="oracle")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--workers", type=int, default=1, help="Pool workers; the largest one's RSS is sampled."
    )
    parser.add_argument("--out", type=Path, default=Path("/tmp/twin-soak"))
    parser.add_argument("--json", action="store_true", help="Print the result as JSON only.")
    args = parser.parse_args()
    if args.out.exists():
        shutil.rmtree(args.out)  # a fresh batch: every trial runs and records
    samples: list[tuple[int, float]] = []
    start = time.monotonic()

    def progress(done: int, total: int) -> None:
        if done:
            samples.append((done, worker_rss_mb()))
            if not args.json and (done % 50 == 0 or done in (10, total)):
                print(f"trial {done}/{total}: worker RSS {samples[-1][1]:.0f} MB", flush=True)

    spec = BatchSpec(args.scenario, args.trials, args.policy, args.seed, rerun=True)
    run_batch(spec, args.out, workers=args.workers, progress=progress, recorder=record_trial)
    wall_s = time.monotonic() - start
    at = dict(samples)
    ref = at.get(10, samples[0][1])
    end = samples[-1][1]
    peak = max(r for _, r in samples)
    result = {
        "trials": args.trials,
        "policy": args.policy,
        "scenario": args.scenario,
        "workers": args.workers,
        "recycle_every": RECORDING_WORKER_TASKS,
        "rss_mb_after_trial_10": round(ref, 1),
        "rss_mb_at_end": round(end, 1),
        "rss_mb_peak": round(peak, 1),
        "end_over_10": round(end / ref, 3),
        "peak_over_10": round(peak / ref, 3),
        "within_goal": end <= GOAL * ref and peak <= GOAL * ref,
        "wall_s": round(wall_s, 1),
        "s_per_trial": round(wall_s / args.trials, 2),
        "recordings": len(list((args.out / "recordings").glob("*.rrd"))),
    }
    print(json.dumps(result, indent=None if args.json else 2))


if __name__ == "__main__":
    main()
