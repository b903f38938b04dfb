"""How much of the arm pose the simulated FMG carries across donnings: issue 14's ridge probe.

Eight sessions as ``twin fmg simulate --motion synthetic:mixed --seconds 60 --session k
--seed S`` makes them (the same motion seed, ``seeds.derive(S, "motion", k)``): 6 train
sessions, 2 new ones to test. Features per 128-sample window (stride 32 train, 8 test): each
channel's mean, mean of the last 16 samples and sd. A standardised ridge regression (lambda
by leave-one-session-out on the 6) predicts

- the wrist and the elbow relative to the shoulder (R^2 over the 3 coordinates together,
  and the RMSE of the Euclidean error in mm);
- each arm DoF: plane of elevation (only windows whose last sample is above 45 degrees of
  elevation, where the plane is defined), elevation, humeral rotation, elbow flexion.

Run twice on the same eight motions: with the shipped re-donning (session k donned as
``twin fmg simulate --session k`` does) and with one fixed donning (session 0's fit for
every session; the noise stream still per session). Prints JSON.

``--seeds S [S ...]`` repeats the whole probe for each seed (new motions, donnings and noise)
and adds each figure's mean and sd over the seeds: two test sessions make one seed's R^2 a
noisy figure, the plane of elevation's most of all.

``--band-follow F`` sets the share of the humerus's axial rotation the band follows
(``twin.fmg.tissue.BAND_AXIAL_FOLLOW``, 0.65 shipped) for the sensitivity table.

``--band-stiffness K`` and ``--strap-stiffness K`` set the holders' stiffness
(``twin.fmg.tension.K_BAND_N_PER_M``, ``K_STRAP_N_PER_M``; 0 is a holder whose tension does
not change with its stretch) for the sensitivity table.

``--strap-stretch bulge`` makes the strap ride with the skin, stretched by the tissue
thickening under it only (``twin.fmg.tension.STRAP_STRETCH_FROM_SKIN`` False; ``both``, the
shipped, adds the skin the girdle drags); ``--strap-friction MU`` sets the strap-skin
friction of the capstan relation (``STRAP_FRICTION_MU``, 0 shipped).

``--skin-follow NEAR FAR`` sets the skin-drag ramp (mm: skin follows a bone fully within
NEAR of it, not at all beyond FAR; ``twin.fmg.tissue.BETA_NEAR_M``, ``BETA_FAR_M``, 30 and 60
shipped).

``--section NAME`` (repeatable: ``harness_back``, ``shoulder_strap``, ``arm_band``) probes
from those sections' channels only (e.g. what the 4 band buttons alone carry).

``--hold NAME`` (repeatable) holds those variations of ``DONNING_SPEC`` at their centre in
every session while the rest re-don as shipped, for the sensitivity table of
docs/fmg-model.md (what each physical cause of donning variation costs the probe).

    taskset -c 0 python benchmarks/fmg_probe.py [--seed 0 | --seeds 0 1 2 3 4] [--seconds 60]
        [--hold NAME ...] [--band-follow F] [--band-stiffness K] [--strap-stiffness K]
        [--strap-stretch both|bulge] [--strap-friction MU] [--skin-follow NEAR FAR]
        [--section NAME ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

import twin.fmg.tension
import twin.fmg.tissue
from twin import seeds
from twin.fmg.device import SimulatedFsrDevice
from twin.fmg.donning import DONNING_SPEC, Variation, draw_values
from twin.fmg.labels import arm_labels
from twin.mocap.synthetic import RATE_HZ, generate_session

WINDOW = 128
LAST = 16
LAMBDAS = (0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0)
N_TRAIN, N_TEST = 6, 2
PLANE_MIN_ELEVATION_RAD = np.radians(45.0)
#: ARM_JOINTS columns of the DoFs probed.
DOFS = {"plane": 0, "elevation": 1, "rotation": 2, "elbow_flexion": 3}


def window_features(counts: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Per channel: window mean, mean of the last 16, sd; windows end at the returned indices."""
    idx = np.arange(WINDOW - 1, len(counts), step)
    c = counts.astype(float)
    cs = np.vstack([np.zeros(c.shape[1]), np.cumsum(c, axis=0)])
    cs2 = np.vstack([np.zeros(c.shape[1]), np.cumsum(c * c, axis=0)])
    mean = (cs[idx + 1] - cs[idx + 1 - WINDOW]) / WINDOW
    last = (cs[idx + 1] - cs[idx + 1 - LAST]) / LAST
    sq = (cs2[idx + 1] - cs2[idx + 1 - WINDOW]) / WINDOW
    sd = np.sqrt(np.maximum(sq - mean * mean, 0.0))
    return np.hstack([mean, last, sd]), idx


def ridge_fit(x: np.ndarray, y: np.ndarray, lam: float):
    mu, sd, ym = x.mean(0), x.std(0) + 1e-9, y.mean(0)
    a = (x - mu) / sd
    w = np.linalg.solve(a.T @ a + lam * np.eye(a.shape[1]), a.T @ (y - ym))
    return lambda z: (z - mu) / sd @ w + ym


def r2(pred: np.ndarray, y: np.ndarray) -> float:
    y = y.reshape(len(y), -1)
    pred = pred.reshape(len(pred), -1)
    return float(1.0 - ((pred - y) ** 2).sum() / ((y - y.mean(0)) ** 2).sum())


def probe(sessions: list[dict], target: str, select=None) -> tuple[float, float]:
    """Held-out R^2 of a ridge probe for ``target`` (lambda by leave-one-session-out), and
    the RMSE of its error vector (the target's units; for a joint, the Euclidean error)."""

    def data(ks, step):
        xs, ys = [], []
        for k in ks:
            x, idx = window_features(sessions[k]["counts"], step)
            y = sessions[k][target][idx]
            keep = np.ones(len(idx), bool) if select is None else select(sessions[k], idx)
            xs.append(x[keep])
            ys.append(y[keep].reshape(keep.sum(), -1))
        return xs, ys

    xs, ys = data(range(N_TRAIN), 32)
    cv = {}
    for lam in LAMBDAS:
        scores = []
        for v in range(N_TRAIN):
            tr = [i for i in range(N_TRAIN) if i != v]
            f = ridge_fit(np.vstack([xs[i] for i in tr]), np.vstack([ys[i] for i in tr]), lam)
            scores.append(r2(f(xs[v]), ys[v]))
        cv[lam] = float(np.mean(scores))
    lam = max(cv, key=lambda k: cv[k])
    f = ridge_fit(np.vstack(xs), np.vstack(ys), lam)
    xt, yt = data(range(N_TRAIN, N_TRAIN + N_TEST), 8)
    pred, true = f(np.vstack(xt)), np.vstack(yt)
    rmse = float(np.sqrt(((pred - true) ** 2).sum(axis=1).mean()))
    return r2(pred, true), rmse


def centre(v: Variation) -> float:
    """The middle of a variation's distribution (mean, median or mid-range)."""
    if v.dist == "normal":
        return v.loc
    if v.dist == "lognormal":
        return float(np.exp(v.loc))
    return 0.5 * (v.loc + v.scale)


def simulate(
    device: SimulatedFsrDevice,
    seed: int,
    seconds: float,
    fixed: bool,
    hold: tuple[str, ...] = (),
    channels: np.ndarray | None = None,
) -> list[dict]:
    """The eight sessions of `twin fmg simulate` (shipped donning, or session 0's for all;
    the variations named in ``hold`` at their centre; only ``channels`` kept when given)."""
    out = []
    fixed_donning = device.don(seed, 0)
    spec = {v.name: v for v in DONNING_SPEC}
    n_buttons = len(device.layout.names)
    for k in range(N_TRAIN + N_TEST):
        motion = generate_session(
            "mixed", round(seconds * RATE_HZ), seeds.derive(seed, "motion", k), device.kinematics
        )
        if fixed:
            donning = dataclasses.replace(fixed_donning, session=k)
        elif hold:
            values = draw_values(seed, k, n_buttons)
            for name in hold:
                c = centre(spec[name])
                values[name] = [c] * n_buttons if spec[name].per_button else c
            donning = device.replay_donning(values, session=k, seed=seed)
        else:
            donning = device.don(seed, k)
        frames, _ = device.counts(motion, donning, seed)
        labels = arm_labels(motion, device.kinematics)
        counts = frames.counts if channels is None else frames.counts[:, channels]
        out.append({"counts": counts, "q": motion.arm_q_rad, **labels})
    return out


def run_seed(
    device: SimulatedFsrDevice,
    seed: int,
    seconds: float,
    hold: list[str],
    sections: list[str] | None = None,
) -> dict:
    """The probe's figures for one seed: shipped and fixed donning, or the held variations;
    from the channels of ``sections`` only when given."""
    result: dict = {"seed": seed, "seconds": seconds, "train": N_TRAIN, "test": N_TEST}
    channels = None
    if sections:
        channels = np.concatenate([device.layout.indices(s) for s in sections])
        result["sections"] = sections
    t0 = time.perf_counter()
    runs = (
        (("held:" + "+".join(hold), False),)
        if hold
        else (("shipped_donning", False), ("fixed_donning", True))
    )
    for name, fixed in runs:
        sessions = simulate(device, seed, seconds, fixed, tuple(hold), channels)
        for s in sessions:
            for dof, col in DOFS.items():
                s[dof] = s["q"][:, col]
        above = lambda s, idx: s["q"][idx, 1] > PLANE_MIN_ELEVATION_RAD  # noqa: E731
        wrist_r2, wrist_rmse_m = probe(sessions, "wrist_rel_shoulder_m")
        elbow_r2, elbow_rmse_m = probe(sessions, "elbow_rel_shoulder_m")
        result[name] = {
            "wrist_r2": round(wrist_r2, 3),
            "elbow_r2": round(elbow_r2, 3),
            "wrist_rmse_mm": round(1000.0 * wrist_rmse_m, 1),
            "elbow_rmse_mm": round(1000.0 * elbow_rmse_m, 1),
            "plane_above_45_r2": round(probe(sessions, "plane", above)[0], 3),
            **{
                f"{dof}_r2": round(probe(sessions, dof)[0], 3)
                for dof in ("elevation", "rotation", "elbow_flexion")
            },
            "channels_stuck_at_0_or_1023": int(
                sum(((s["counts"] >= 1023) | (s["counts"] == 0)).all(0).sum() for s in sessions)
            ),
        }
    result["seconds_taken"] = round(time.perf_counter() - t0, 1)
    return result


def spread(per_seed: list[dict]) -> dict:
    """Mean and sd over the seeds of every figure of every donning run."""
    out: dict = {}
    for run in (k for k, v in per_seed[0].items() if isinstance(v, dict)):
        for stat, fn in (("mean", np.mean), ("sd", np.std)):
            out.setdefault(stat, {})[run] = {
                key: round(float(fn([r[run][key] for r in per_seed])), 3)
                for key in per_seed[0][run]
                if key.endswith(("_r2", "_mm"))
            }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seeds", type=int, nargs="+", help="repeat for each seed; mean and sd")
    parser.add_argument("--seconds", type=float, default=60.0)
    names = [v.name for v in DONNING_SPEC]
    parser.add_argument("--hold", action="append", default=[], choices=names, metavar="NAME")
    parser.add_argument("--band-follow", type=float, help="BAND_AXIAL_FOLLOW for this run")
    parser.add_argument("--band-stiffness", type=float, help="K_BAND_N_PER_M for this run")
    parser.add_argument("--strap-stiffness", type=float, help="K_STRAP_N_PER_M for this run")
    parser.add_argument(
        "--strap-stretch",
        choices=("both", "bulge"),
        help="what lengthens the strap: bulge and dragged skin (shipped), or the bulge only",
    )
    parser.add_argument("--strap-friction", type=float, help="STRAP_FRICTION_MU for this run")
    parser.add_argument(
        "--skin-follow",
        type=float,
        nargs=2,
        metavar=("NEAR_MM", "FAR_MM"),
        help="skin-drag ramp for this run (BETA_NEAR_M, BETA_FAR_M in mm)",
    )
    parser.add_argument(
        "--section",
        action="append",
        choices=("harness_back", "shoulder_strap", "arm_band"),
        help="probe from this section's channels only (repeatable)",
    )
    args = parser.parse_args()
    if args.band_follow is not None:
        twin.fmg.tissue.BAND_AXIAL_FOLLOW = args.band_follow
    if args.band_stiffness is not None:
        twin.fmg.tension.K_BAND_N_PER_M = args.band_stiffness
    if args.strap_stiffness is not None:
        twin.fmg.tension.K_STRAP_N_PER_M = args.strap_stiffness
    if args.strap_stretch is not None:
        twin.fmg.tension.STRAP_STRETCH_FROM_SKIN = args.strap_stretch == "both"
    if args.strap_friction is not None:
        twin.fmg.tension.STRAP_FRICTION_MU = args.strap_friction
    if args.skin_follow is not None:
        near, far = args.skin_follow
        if not 0 <= near < far:
            parser.error(f"--skin-follow needs 0 <= NEAR < FAR, got {near} {far}")
        twin.fmg.tissue.BETA_NEAR_M, twin.fmg.tissue.BETA_FAR_M = near / 1e3, far / 1e3
    device = SimulatedFsrDevice()
    if not args.seeds:
        print(
            json.dumps(run_seed(device, args.seed, args.seconds, args.hold, args.section), indent=2)
        )
        return
    per_seed = [run_seed(device, s, args.seconds, args.hold, args.section) for s in args.seeds]
    out = {
        "seeds": args.seeds,
        "seconds": args.seconds,
        "band_follow": twin.fmg.tissue.BAND_AXIAL_FOLLOW,
        "band_stiffness_n_per_m": twin.fmg.tension.K_BAND_N_PER_M,
        "strap_stiffness_n_per_m": twin.fmg.tension.K_STRAP_N_PER_M,
        "strap_stretch_from_skin": twin.fmg.tension.STRAP_STRETCH_FROM_SKIN,
        "strap_friction_mu": twin.fmg.tension.STRAP_FRICTION_MU,
        "skin_follow_m": [twin.fmg.tissue.BETA_NEAR_M, twin.fmg.tissue.BETA_FAR_M],
        "sections": args.section,
        **spread(per_seed),
        "per_seed": per_seed,
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
