"""Environment steps per second of ``twin.env.HriEnv`` on one core (issue 19).

``taskset -c 0 python benchmarks/env_steps.py [--episodes 3] [--ticks-per-step 5]``

Runs whole episodes of the estimator-driven environment (the shipped estimator, blocking
and natural alternating, a constant full-speed action so every episode runs its path) and
reports agent steps per second and control ticks per second over the stepping (resets,
which compute the worn device's frames and run the 1.5 s pre-roll, timed apart). Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from twin.env.hri_env import HriEnv
from twin.hri.trial import TrialRunner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--ticks-per-step", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    runner = TrialRunner()
    envs = {
        s: HriEnv(s, seed=args.seed, ticks_per_step=args.ticks_per_step, runner=runner)
        for s in ("blocking", "natural")
    }
    envs["blocking"].reset()  # warm-up: estimator load, device build, numba
    steps = ticks = 0
    step_s = reset_s = 0.0
    cpu0 = time.process_time()
    for k in range(args.episodes):
        env = envs["blocking" if k % 2 == 0 else "natural"]
        t0 = time.perf_counter()
        ts = env.reset()
        reset_s += time.perf_counter() - t0
        t0 = time.perf_counter()
        while not ts.last():
            ts = env.step(np.array([1.0]))
            steps += 1
        step_s += time.perf_counter() - t0
        assert env.last_result is not None
        ticks += int((~env.last_result.log.in_preroll).sum())
    print(
        json.dumps(
            {
                "episodes": args.episodes,
                "ticks_per_step": args.ticks_per_step,
                "steps": steps,
                "steps_per_s": round(steps / step_s, 1),
                "ticks_per_s": round(ticks / step_s, 1),
                "reset_s_mean": round(reset_s / args.episodes, 2),
                "cpu_s": round(time.process_time() - cpu0, 1),
                "cpus_allowed": len(os.sched_getaffinity(0)),
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
