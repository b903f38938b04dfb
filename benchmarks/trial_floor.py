"""The floor of a trial's realtime factor on this machine: what the calls a trial cannot do
without cost per simulated second, each measured back to back in one process.

- physics: ``mj_step`` of the trial scene inside a real oracle trial (MuJoCo's own
  ``mjTIMER_STEP``), times 500 steps a simulated second;
- device: the worn device's MuJoCo work per FSR frame (MyoArm's kinematics, tendon
  wrapping, moment arms and inverse dynamics, the calls ``twin.fmg.body`` makes), at the
  trial motion's poses, times 100 frames a second; and the whole device model's frames
  (``device.counts``), for comparison;
- estimator: the fast path's FLOPs a window over this core's measured GEMM rate
  (``floor_ms`` of ``twin bench latency``), times 100 estimates a second; and its measured
  batch-1 time on the trial's frames.

The floor realtime factor is 1 s over the sum: the oracle trial needs physics only, the
estimator-driven one all three. Everything else a trial does (control, policy, ground
truth, recording) is left out, so the real factor is below it.

Run:  taskset -c 0 python benchmarks/trial_floor.py [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco
import numpy as np

from policies import make_policy
from twin.estimation.blas import single_blas_thread
from twin.estimation.fast import FastTST, gemm_rate_flops
from twin.hri.batch import trial_seed
from twin.hri.sensing import _device, _estimator
from twin.hri.trial import TrialConfig, TrialRunner
from twin.scene.workstation import CONTROL_DT_S, PHYSICS_DT_S

FRAMES_PER_S = round(1.0 / CONTROL_DT_S)
STEPS_PER_S = round(1.0 / PHYSICS_DT_S)


def _best_mean(fn, repeats: int = 3) -> float:
    """The best of ``repeats`` runs of ``fn`` (which returns seconds per call)."""
    return min(fn() for _ in range(repeats))


def device_mujoco_frame_s(arm_q_rad: np.ndarray) -> float:
    """Seconds a frame of the MuJoCo calls the device model's body state makes."""
    body = _device().body
    m, d = body.model, body.data
    qpos = body.full_qpos(arm_q_rad)
    rne = np.empty(m.nv)

    def run() -> float:
        t0 = time.perf_counter()
        for q in qpos:
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_tendon(m, d)
            mujoco.mj_transmission(m, d)
            mujoco.mj_comVel(m, d)
            mujoco.mj_rne(m, d, 1, rne)
        return (time.perf_counter() - t0) / len(qpos)

    return _best_mean(run)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    args = ap.parse_args()

    runner = TrialRunner()
    device = _device()
    estimator = _estimator("default")
    config = TrialConfig("blocking", 0, trial_seed(0, "blocking", 0), "oracle")
    motion, description = runner.motion_for(config)
    runner.run(config, motion, None, make_policy("oracle"))
    step_timer = runner.ws.data.timer[mujoco.mjtTimer.mjTIMER_STEP]
    step_s = step_timer.duration / step_timer.number

    device_frame_s = device_mujoco_frame_s(motion.arm_q_rad)
    donning = device.don(config.seed, session=config.seed % 1_000_000)
    t0 = time.perf_counter()
    frames, _ = device.counts(motion, donning, config.seed)
    device_model_frame_s = (time.perf_counter() - t0) / len(motion)

    fast = FastTST(estimator.ckpt.model, estimator.ckpt.normaliser)
    floor_s = fast.flops() / gemm_rate_flops()
    counts = frames.counts[frames.ok].astype(np.float64)
    times = []
    with single_blas_thread():
        for row in counts:
            t0 = time.perf_counter()
            pose = fast.push(row)
            if pose is not None:
                times.append(time.perf_counter() - t0)
    estimate_p50_s = float(np.median(times))

    per_s = {
        "physics": STEPS_PER_S * step_s,
        "device_mujoco": FRAMES_PER_S * device_frame_s,
        "estimator_floor": FRAMES_PER_S * floor_s,
    }
    out = {
        "mj_step_us": round(step_s * 1e6, 1),
        "device_mujoco_frame_us": round(device_frame_s * 1e6, 1),
        "device_model_frame_us": round(device_model_frame_s * 1e6, 1),
        "estimator_floor_us": round(floor_s * 1e6, 1),
        "estimator_p50_us": round(estimate_p50_s * 1e6, 1),
        "ms_per_simulated_s": {k: round(v * 1e3, 1) for k, v in per_s.items()},
        "floor_realtime_factor_oracle": round(1.0 / per_s["physics"], 1),
        "floor_realtime_factor_estimator_driven": round(1.0 / sum(per_s.values()), 1),
    }
    if not args.json:
        print(f"trial: {description}")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
