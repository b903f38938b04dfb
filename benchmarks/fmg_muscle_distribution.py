"""What the static optimisation asks of the shoulder muscles: issue 14's defect 5 in figures.

Over ``--sessions`` synthetic ``mixed`` motions of ``--seconds`` each (the motions of
``twin fmg simulate --motion synthetic:mixed --session k --seed S``), per frame:

- ``jump_share``: frames where some arm muscle's activation changes by >= 0.1 within 10 ms
  (one sample), a toggling solution rather than a physiological one;
- ``rotator_cuff_mean``: the mean activation of SUPSP, INFSP, SUBSC and TMIN on frames
  above 60 degrees of elevation (EMG: tens of % MVC there);
- ``biceps_long_toggle_share``: frames where the biceps long head jumps by >= 0.1;
- ``glenoid_inside_share``: frames whose load on the glenoid lies inside the stability
  pyramid (``GLENOID_STABILITY_RATIO``, within 1 N of its faces), the 99th percentile of the
  shear beyond the faces (N), and the median angle of the load from the fossa's inward
  normal;
- ``torque_residual_p99_nm``.

``--no-stability`` solves without the stability rows (the distribution before them). Prints
JSON.

    taskset -c 0 python benchmarks/fmg_muscle_distribution.py [--seed 0] [--seconds 60]
        [--no-stability]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import twin.fmg.muscles
from twin import seeds
from twin.fmg.device import CHUNK_FRAMES, SimulatedFsrDevice
from twin.mocap.synthetic import RATE_HZ, generate_session

CUFF = ("SUPSP", "INFSP", "SUBSC", "TMIN")
#: A load within this much shear (N) of the pyramid's faces counts as inside (on the rim).
INSIDE_TOLERANCE_N = 1.0
ARM_MUSCLES = 31  # MyoArm's shoulder, elbow and forearm muscles come first


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--sessions", type=int, default=2)
    parser.add_argument("--no-stability", action="store_true")
    args = parser.parse_args()
    if args.no_stability:
        twin.fmg.muscles.GH_STABILITY_WEIGHT = 0.0
    ratios = np.array(twin.fmg.muscles.GLENOID_STABILITY_RATIO)
    t0 = time.perf_counter()
    device = SimulatedFsrDevice()
    mm = device.muscles
    names = list(mm.names)
    cuff = [names.index(n) for n in CUFF]
    bic = names.index("BIClong")
    acts, elev, inside, outside_n, angle, residual = [], [], [], [], [], []
    for k in range(args.sessions):
        motion = generate_session(
            "mixed",
            round(args.seconds * RATE_HZ),
            seeds.derive(args.seed, "motion", k),
            device.kinematics,
        )
        for start in range(0, len(motion), CHUNK_FRAMES):
            st = device.body.state(motion, start, min(start + CHUNK_FRAMES, len(motion)))
            ms = mm(st)
            acts.append(ms.activation[:, :ARM_MUSCLES])
            residual.append(ms.torque_residual_nm)
            load = mm.glenoid_load(st, ms.force_n)
            n, axes = mm.glenoid_frame(st)
            comp = -(load * n).sum(axis=1)
            shear = np.einsum("ti,tik->tk", load, axes)
            excess = (np.abs(shear) - ratios * comp[:, None]).max(axis=1)
            inside.append(excess <= INSIDE_TOLERANCE_N)
            outside_n.append(np.maximum(excess, 0.0))
            angle.append(np.degrees(np.arctan2(np.linalg.norm(shear, axis=1), comp)))
        elev.append(motion.arm_q_rad[:, 1])
    a = np.vstack(acts)
    e = np.concatenate(elev)
    # Jumps within a session only: drop the first frame of each session.
    starts = np.cumsum([0, *[len(x) for x in elev]])[:-1]
    da = np.abs(np.diff(a, axis=0))
    keep = np.ones(len(da), bool)
    keep[starts[1:] - 1] = False
    high = e > np.radians(60)
    out = {
        "seed": args.seed,
        "seconds": args.seconds,
        "sessions": args.sessions,
        "stability_rows": not args.no_stability,
        "frames": len(a),
        "jump_share": float((da[keep].max(axis=1) >= 0.1).mean()),
        "biceps_long_toggle_share": float((da[keep, bic] >= 0.1).mean()),
        "rotator_cuff_mean_above_60deg": {
            n: round(float(a[high, c].mean()), 3) for n, c in zip(CUFF, cuff, strict=True)
        },
        "glenoid_inside_share": float(np.concatenate(inside).mean()),
        "glenoid_excess_shear_p99_n": float(np.percentile(np.concatenate(outside_n), 99)),
        "glenoid_angle_median_deg": float(np.median(np.concatenate(angle))),
        "torque_residual_p99_nm": float(np.percentile(np.concatenate(residual), 99)),
        "seconds_taken": round(time.perf_counter() - t0, 1),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
