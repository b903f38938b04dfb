"""Training speed of the TST (and a baseline) per epoch, extrapolated to the paper's scale.

Random counts and labels (speed does not depend on them) in a temporary dataset of
``--sessions`` x ``--samples``; one masked-reconstruction and one supervised epoch each.
The paper's dataset is 48 sessions x 20,000 samples: ~15,000 training windows per epoch
at stride 64. ``taskset -c 0 python benchmarks/estimation_training.py``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from twin.data.build import write_dataset
from twin.data.session import SessionArrays
from twin.estimation.train import TrainConfig, train_model

PAPER_TRAIN_WINDOWS = 46 * ((20_000 - 128) // 64 + 1)  # 48 sessions less val and test


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sessions", type=int, default=6)
    parser.add_argument("--samples", type=int, default=6000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--models", default="transformer,cnn1d")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    n = args.samples
    sessions = [
        SessionArrays(
            np.arange(n) / 100.0,
            rng.integers(0, 1024, (n, 32)),
            rng.normal(size=(n, 3)) * 0.05,
            rng.normal(size=(n, 3)) * 0.1,
            {"user": "u0", "session_index": i},
        )
        for i in range(args.sessions)
    ]
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        write_dataset(Path(tmp) / "d", sessions, 0, "benchmarks/estimation_training.py")
        cfg = TrainConfig(epochs=1, pretrain_epochs=1, n_test=0, threads=args.threads)
        for name in args.models.split(","):
            ckpt, _ = train_model(name, Path(tmp) / "d", Path(tmp) / name, 0, cfg, False)
            windows = ckpt.record["n_windows"]["train"]
            epochs = [h for p in ckpt.record["phases"].values() for h in p["history"]]
            if not epochs:  # ridge: one closed-form solve
                continue
            # Wall time of an epoch: its training steps and the validation pass.
            s_per_epoch = float(np.mean([h["seconds"] for h in epochs]))
            results[name] = {
                "train_windows": windows,
                "seconds_per_epoch": s_per_epoch,
                "train_windows_per_s": windows / s_per_epoch,
                "paper_scale_seconds_per_epoch": PAPER_TRAIN_WINDOWS * s_per_epoch / windows,
            }
    print(json.dumps({"threads": args.threads, "models": results}, indent=2))


if __name__ == "__main__":
    main()
