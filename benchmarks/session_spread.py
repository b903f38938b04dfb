"""How far a dataset's sessions move each channel's level and swing, in a checkpoint's units.

Each session's per-channel mean and sd of the normalised counts (the checkpoint's
normaliser); across sessions, the sd of the means (a level shift, in normalised sd) and the
relative spread of the sds (a gain, sd / mean). Every session is a new motion and a new
donning, so this bounds what a re-donning does to one channel. docs/estimation.md (donning
augmentation) takes the scale of `train_offset_sd` / `train_gain_sd` from it. Prints JSON.

Run:  python benchmarks/session_spread.py --data runs/s12/ds_paper --checkpoint default
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from twin.data.manifest import load_session, read_manifest
from twin.estimation.checkpoint import load_checkpoint


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="dataset folder")
    ap.add_argument("--checkpoint", default="default", help="whose normaliser")
    args = ap.parse_args()

    norm = load_checkpoint(args.checkpoint).normaliser
    manifest = read_manifest(args.data)
    means, sds = [], []
    for entry in manifest.sessions:
        x = norm.counts(load_session(args.data, entry).counts)
        means.append(x.mean(axis=0))
        sds.append(x.std(axis=0))
    level = np.std(means, axis=0)
    gain = np.std(sds, axis=0) / np.mean(sds, axis=0)
    out = {
        "data": str(args.data),
        "checkpoint": args.checkpoint,
        "sessions": len(means),
        "level_shift_sd": {
            "median": float(np.median(level)),
            "min": float(level.min()),
            "max": float(level.max()),
            "per_channel": np.round(level, 3).tolist(),
        },
        "gain_spread": {
            "median": float(np.median(gain)),
            "min": float(gain.min()),
            "max": float(gain.max()),
            "per_channel": np.round(gain, 3).tolist(),
        },
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
