"""Is the simulated FMG signal informative but not trivial? Ridge regression across sessions.

Each session is a new synthetic 'mixed' motion and a new donning (same device, same wearer).
Features per 128-sample window: mean and last value of each of the 32 channels. A ridge
regression (lambda chosen by leave-one-session-out on the training sessions) is trained on
some sessions and tested on others. Prints JSON: wrist and elbow R^2 and mean Euclidean
error (mm) on the held-out sessions, the same for a mean-only baseline, and the
distribution of the channels' ranges (some channels nearly uninformative, as on the real
device). The paper's Transformer reaches 60 mm (elbow) / 120 mm (wrist).

    taskset -c 0 python benchmarks/fmg_informativeness.py
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from twin.fmg.device import SimulatedFsrDevice
from twin.mocap.synthetic import generate_session

WINDOW = 128
LAMBDAS = (1.0, 10.0, 100.0, 1000.0, 10000.0)


def window_features(counts: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean and last value of each channel over windows ending at the returned indices."""
    idx = np.arange(WINDOW - 1, len(counts), step)
    c = counts.astype(float)
    cs = np.vstack([np.zeros(c.shape[1]), np.cumsum(c, axis=0)])
    return np.hstack([(cs[idx + 1] - cs[idx + 1 - WINDOW]) / WINDOW, c[idx]]), idx


class Ridge:
    """Standardised ridge regression (closed form)."""

    def __init__(self, lam: float) -> None:
        self.lam = lam

    def fit(self, x: np.ndarray, y: np.ndarray) -> Ridge:
        self.mu, self.sd, self.ym = x.mean(0), x.std(0) + 1e-9, y.mean(0)
        a = (x - self.mu) / self.sd
        self.w = np.linalg.solve(a.T @ a + self.lam * np.eye(a.shape[1]), a.T @ (y - self.ym))
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mu) / self.sd @ self.w + self.ym


def r2(pred: np.ndarray, y: np.ndarray) -> float:
    return float(1.0 - ((pred - y) ** 2).sum() / ((y - y.mean(0)) ** 2).sum())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=8)
    parser.add_argument("--test-sessions", type=int, default=2)
    parser.add_argument("--samples", type=int, default=6000, help="samples per session (100 Hz)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    device = SimulatedFsrDevice()
    sessions = []
    for k in range(args.sessions):
        motion = generate_session("mixed", args.samples, args.seed * 1000 + k, device.kinematics)
        rec = device.record(motion, session=k, seed=args.seed)
        sessions.append(rec)
    n_train = args.sessions - args.test_sessions

    def data(ks, step, key):
        xs, ys = [], []
        for k in ks:
            x, idx = window_features(sessions[k].frames.counts, step)
            xs.append(x)
            ys.append(sessions[k].labels[key][idx])
        return xs, ys

    result: dict = {
        "sessions": args.sessions,
        "test_sessions": args.test_sessions,
        "samples": args.samples,
    }
    for key, name in (("wrist_rel_shoulder_m", "wrist"), ("elbow_rel_shoulder_m", "elbow")):
        xs, ys = data(range(n_train), WINDOW // 2, key)
        # Leave one training session out to choose lambda.
        cv = {}
        for lam in LAMBDAS:
            scores = []
            for v in range(n_train):
                tr = [i for i in range(n_train) if i != v]
                m = Ridge(lam).fit(np.vstack([xs[i] for i in tr]), np.vstack([ys[i] for i in tr]))
                scores.append(r2(m.predict(xs[v]), ys[v]))
            cv[lam] = float(np.mean(scores))
        lam = max(cv, key=cv.get)
        model = Ridge(lam).fit(np.vstack(xs), np.vstack(ys))
        xt, yt = data(range(n_train, args.sessions), 8, key)
        xt, yt = np.vstack(xt), np.vstack(yt)
        pred = model.predict(xt)
        base = np.broadcast_to(np.vstack(ys).mean(0), yt.shape)
        # Each channel alone (its mean and last value): how much of the label it carries.
        single = [
            r2(
                Ridge(lam)
                .fit(np.vstack(xs)[:, [c, c + 32]], np.vstack(ys))
                .predict(xt[:, [c, c + 32]]),
                yt,
            )
            for c in range(32)
        ]
        result[name] = {
            "lambda": lam,
            "cv_r2": round(cv[lam], 3),
            "test_r2": round(r2(pred, yt), 3),
            "test_mean_error_mm": round(float(np.linalg.norm(pred - yt, axis=1).mean() * 1000), 1),
            "baseline_mean_error_mm": round(
                float(np.linalg.norm(base - yt, axis=1).mean() * 1000), 1
            ),
            "single_channel_test_r2": [round(v, 2) for v in single],
            "channels_single_r2_below_0_05": int(sum(v < 0.05 for v in single)),
        }

    counts = np.vstack([s.frames.counts for s in sessions]).astype(float)
    # Within a session (one donning): what the motion moves; the median over sessions.
    span = np.median(
        [
            np.percentile(s.frames.counts, 99, axis=0) - np.percentile(s.frames.counts, 1, axis=0)
            for s in sessions
        ],
        axis=0,
    )
    result["channels"] = {
        "count_min": int(counts.min()),
        "count_max": int(counts.max()),
        "median_counts_p5_p50_p95": np.percentile(np.median(counts, axis=0), [5, 50, 95])
        .round(0)
        .tolist(),
        "span_p1_p99_counts_min_median_max": [
            round(float(span.min())),
            round(float(np.median(span))),
            round(float(span.max())),
        ],
        "channels_span_below_30_counts": int((span < 30).sum()),
        "donning_sd_of_session_medians_counts_median": round(
            float(
                np.median(np.std([np.median(s.frames.counts, axis=0) for s in sessions], axis=0))
            ),
            1,
        ),
        "channels_span_above_150_counts": int((span > 150).sum()),
        "span_p1_p99_per_channel": span.round(0).astype(int).tolist(),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
