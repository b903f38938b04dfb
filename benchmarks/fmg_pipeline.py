"""FMG pipeline throughput: motion -> kinematics -> muscles -> button forces -> counts (+ labels).

Run pinned to one core: ``taskset -c 0 python benchmarks/fmg_pipeline.py``. Prints JSON with
frames per second for the whole pipeline (SimulatedFsrDevice.record, after setup and motion
generation) and per stage, and the time the paper-scale dataset (48 sessions x 20,000
samples) would take on 2 cores (one process per core). Goal (issue 4): >= 5,000 frames/s.
Both wall-clock and process CPU time are reported (best of the repeats).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from twin.fmg.device import SimulatedFsrDevice
from twin.fmg.labels import arm_labels
from twin.fmg.tissue import TissueModel
from twin.mocap.synthetic import generate_session

GOAL_FPS = 5000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=20_000, help="frames per session")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    device = SimulatedFsrDevice()
    motion = generate_session("mixed", args.frames, args.seed, device.kinematics)
    n = len(motion)

    # Wall clock, and this process's CPU time (the machine's cores are shared: the CPU time
    # is what the pipeline itself costs when another process holds the core part of the time).
    best, best_cpu = np.inf, np.inf
    for r in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        device.record(motion, session=r, seed=args.seed)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)

    # Per stage (CPU time), on one chunk-sized block, best of repeats.
    donning = device.don(args.seed, 0)
    tissue = TissueModel(device.body, device.muscles, device.layout, donning)
    block = min(1024, n)
    stages = {
        "body_state_mujoco": np.inf,
        "muscles": np.inf,
        "tissue": np.inf,
        "fsr": np.inf,
        "labels": np.inf,
    }
    for _ in range(args.repeats):
        t0 = time.process_time()
        st = device.body.state(motion, 0, block)
        t1 = time.process_time()
        ms = device.muscles(st)
        t2 = time.process_time()
        f = tissue.forces_n(st, ms)
        t3 = time.process_time()
        device.sensors.counts(
            f, st.t_s, donning.temperature_rise_at(st.t_s), np.random.default_rng(0)
        )
        t4 = time.process_time()
        sub = type(motion)(
            motion.t_s[:block], motion.arm_q_rad[:block], motion.co_contraction[:block]
        )
        arm_labels(sub, device.kinematics)
        t5 = time.process_time()
        for k, dt in zip(stages, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
            stages[k] = min(stages[k], dt)

    fps = n / best
    result = {
        "frames": n,
        "pipeline_fps": round(fps),
        "pipeline_fps_cpu_time": round(n / best_cpu),
        "goal_fps": GOAL_FPS,
        "goal_met": bool(fps >= GOAL_FPS),
        "stage_cpu_us_per_frame": {k: round(v / block * 1e6, 1) for k, v in stages.items()},
        "paper_dataset_minutes_on_2_cores": round(48 * 20_000 / (2 * fps) / 60.0, 2),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
