"""Where in the motion an estimator errs: joint RMSE binned by how fast the true elbow moves.

Reads each checkpoint on the same windows (stride 1 over ``--split`` of ``--data``) and bins
every window by the true elbow's speed at its last sample (from consecutive windows of one
session, 100 Hz). A model whose error grows with speed lags or smooths the motion; one that
errs where the arm is still misreads the static pressure levels a pose sets. docs/results.md
(Table I) reads the CNN-LSTM's lead over the Transformer off it. Prints JSON. Windows
come at stride 1 (as ``twin evaluate`` reads them), so consecutive windows are 10 ms apart.

Run:  python benchmarks/error_by_speed.py --data runs/s12/ds_paper \
          --checkpoint default --checkpoint runs/s12/cnn_lstm_s0 [--split test]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from twin.estimation.calibration import joint_errors_m
from twin.estimation.evaluate import predict_checkpoints

#: Bin edges of the true elbow's speed (m/s): still, slow, moderate, fast, reaching.
SPEED_EDGES_MPS = (0.0, 0.05, 0.15, 0.3, 0.6, np.inf)
SAMPLE_RATE_HZ = 100.0


def elbow_speed_mps(true_m: np.ndarray, session_start: np.ndarray) -> np.ndarray:
    """Speed of the true elbow (m/s) at each window's last sample, (W,): the step from the
    previous window of the same session (stride 1), 0 at a session's first window."""
    step = np.linalg.norm(np.diff(true_m[:, :3], axis=0), axis=1) * SAMPLE_RATE_HZ
    speed = np.concatenate([[0.0], step])
    speed[session_start] = 0.0
    return speed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="dataset folder")
    ap.add_argument("--checkpoint", action="append", required=True, help="repeatable")
    ap.add_argument("--split", default="test", help="test, val, train or all (twin evaluate)")
    args = ap.parse_args()

    keys, windows, true, preds = predict_checkpoints(args.checkpoint, args.data, args.split)
    starts = np.flatnonzero(np.r_[True, np.diff(windows.index.session) != 0])
    bins = np.digitize(elbow_speed_mps(true, starts), SPEED_EDGES_MPS[1:-1])
    n_bins = len(SPEED_EDGES_MPS) - 1
    # The last bin is open: its upper edge is written as null (JSON has no infinity).
    edges = [float(x) if np.isfinite(x) else None for x in SPEED_EDGES_MPS]
    out: dict = {
        "data": str(args.data),
        "split": args.split,
        "edges_mps": edges,
        "sessions": keys,
        "windows_per_bin": np.bincount(bins, minlength=n_bins).tolist(),
        "models": {},
    }
    for spec, pred in zip(args.checkpoint, preds, strict=True):
        errors_mm = joint_errors_m(pred, true) * 1000.0
        row: dict = {}
        for j, joint in enumerate(("elbow", "wrist")):
            e = errors_mm[:, j]
            row[f"{joint}_rmse_mm"] = [
                round(float(np.sqrt(np.mean(e[bins == b] ** 2))), 1) if np.any(bins == b) else None
                for b in range(n_bins)
            ]
            row[f"{joint}_rmse_all_mm"] = round(float(np.sqrt(np.mean(e**2))), 1)
        out["models"][spec] = row
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
