"""Would averaging estimators read fresh donnings better than each one alone?

Each checkpoint predicts every stride-1 window of the datasets (``--split all``, as ``twin
evaluate`` reads fresh donnings); the ensemble's estimate is the members' mean position in
metres, so members with different normalisers or splits may be mixed. Prints JSON: per
dataset, each member's and the ensemble's elbow and wrist RMSE (mm). Nothing is trained or
written: this measures whether an ensemble is worth making (docs/results.md, Table I);
``twin ensemble`` makes one as a checkpoint, of members that share their normaliser.

    python benchmarks/estimator_ensemble.py --data DIR [DIR ...] \
        --checkpoint A --checkpoint B [--checkpoint C ...] [--split all]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from twin.estimation.evaluate import pose_metrics, predict_checkpoints


def _rmse_mm(pred_m: np.ndarray, true_m: np.ndarray) -> dict[str, float]:
    m = pose_metrics(pred_m, true_m)
    return {"elbow_rmse_mm": m["elbow_rmse_mm"], "wrist_rmse_mm": m["wrist_rmse_mm"]}


def ensemble_rmse(checkpoints: list[str], data_dir: Path, split: str) -> dict[str, object]:
    """Each member's and the members' mean's RMSE on one dataset.

    Raises:
        DatasetError: the members do not read the same windows (their true poses differ).
    """
    keys, windows, true, preds = predict_checkpoints(checkpoints, data_dir, split)
    return {
        "members": {name: _rmse_mm(p, true) for name, p in zip(checkpoints, preds, strict=True)},
        "sessions": keys,
        "n_windows": len(windows),
        "ensemble": _rmse_mm(np.mean(preds, axis=0), true),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--data", type=Path, nargs="+", required=True)
    parser.add_argument("--checkpoint", action="append", required=True)
    parser.add_argument("--split", default="all")
    args = parser.parse_args()
    if len(args.checkpoint) < 2:
        parser.error("an ensemble needs at least two --checkpoint")
    result = {
        "checkpoints": args.checkpoint,
        "split": args.split,
        "datasets": {str(d): ensemble_rmse(args.checkpoint, d, args.split) for d in args.data},
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
