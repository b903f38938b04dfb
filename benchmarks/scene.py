"""Scene speed: full steps (Panda under dynamics + kinematic MyoArm) and kinematic frames.

"Full" is one control tick at 100 Hz with five 2 ms physics steps, the human written
kinematically before each, the true clearance and contacts measured after. It is run for
the scene with MyoArm's 63 muscles kept (they are computed but never act) and without them.

Run pinned to one core:  taskset -c 0 python benchmarks/scene.py
Goal (issue 2): >= 10x real time for the full scene.
"""

from __future__ import annotations

import json
import os
import time

import mujoco
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from twin.scene.drive import scripted_crossing_reach
from twin.scene.sim import WorkstationSim
from twin.scene.task import PickAndPlaceTask
from twin.scene.workstation import CONTROL_DT_S, Workstation


def bench_full(ws: Workstation, measure_clearance: bool) -> dict:
    task = PickAndPlaceTask(ws, loop=True)
    sim = WorkstationSim(ws, task, scripted_crossing_reach(ws), measure_clearance=measure_clearance)
    ticks = 1500  # 15 s simulated
    t0 = time.perf_counter()
    for _ in range(ticks):
        sim.tick()
    wall = time.perf_counter() - t0
    sim_s = ticks * CONTROL_DT_S
    return {
        "sim_s": sim_s,
        "wall_s": round(wall, 3),
        "real_time_factor": round(sim_s / wall, 1),
        "physics_steps_per_s": round(ticks * sim.substeps / wall),
        "control_ticks_per_s": round(ticks / wall),
    }


def bench_kinematic(ws: Workstation) -> dict:
    m, d = ws.model, ws.data
    motion = scripted_crossing_reach(ws)
    frames = 20000
    t0 = time.perf_counter()
    for i in range(frames):
        ws.set_human_arm(motion.arm_q_rad[i % len(motion)])
        mujoco.mj_kinematics(m, d)
    wall = time.perf_counter() - t0
    return {"frames": frames, "frames_per_s": round(frames / wall)}


def main() -> None:
    ws = Workstation(muscles=True)
    lean = Workstation(muscles=False)
    result = {
        "with_muscles": {
            "full_with_clearance": bench_full(ws, True),
            "full_without_clearance": bench_full(ws, False),
        },
        "kinematic_human_without_muscles": {
            "full_with_clearance": bench_full(lean, True),
            "full_without_clearance": bench_full(lean, False),
        },
        "kinematic_only": bench_kinematic(ws),
        "cpu_affinity": sorted(os.sched_getaffinity(0)),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
