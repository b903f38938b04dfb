"""A dataset whose session-level donning spread is scaled: how Table I's models answer it.

The system-identification question of issue 14: the twin's baselines read its device
better than the paper's read the real one, while its Transformer is at the paper's level.
Would a wider donning spread (within the sources' physical ranges) move the models towards
the paper's figures and ordering? This builds the paper's 48 x 20,000 sessions with every
session-level placement cause of :data:`twin.fmg.donning.DONNING_SPEC` (harness shift,
rotation and tension, strap slide, band rotation, slide and tension) drawn with its sd
(normal) or log-sd (lognormal) times ``--scale``, truncated to the same physical ranges;
the per-button seating and the slow drifts are left as shipped. The manifest records the
scaled spec's digest, so such a folder is never taken for the shipped device's data.

Run:  python benchmarks/donning_scale.py --scale 1.5 --out DIR [--sessions 48]
          [--samples 20000] [--seed 0]
then  twin train --model M --data DIR --out CKPT --seed 0
          --config benchmarks/configs/paper.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import twin.fmg.donning as donning
from twin.data.build import build_dataset

#: The session-level placement causes whose spread is scaled.
PLACEMENT = (
    "harness_shift_u_m",
    "harness_shift_v_m",
    "harness_rotation_rad",
    "harness_tension",
    "strap_slide_m",
    "band_rotation_rad",
    "band_slide_m",
    "band_tension",
)


def scaled_spec(scale: float) -> tuple[donning.Variation, ...]:
    """:data:`DONNING_SPEC` with the placement causes' spread times ``scale``."""
    out = []
    for v in donning.DONNING_SPEC:
        if v.name in PLACEMENT:
            if v.dist not in ("normal", "lognormal"):
                raise ValueError(f"{v.name}: cannot scale a {v.dist} spread")
            v = dataclasses.replace(v, scale=v.scale * scale)
        out.append(v)
    return tuple(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scale", type=float, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--sessions", type=int, default=48)
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if not args.scale > 0:
        raise SystemExit(f"--scale must be positive, got {args.scale}")
    spec = scaled_spec(args.scale)
    # In this process only (workers=1): draw_values and the spec's digest read the module's
    # tuple at call time.
    donning.DONNING_SPEC = spec
    donning._SPEC_BY_NAME = {v.name: v for v in spec}
    manifest = build_dataset(
        args.out, ["train"], args.sessions, args.samples, args.seed, workers=1, progress=False
    )
    print(
        json.dumps(
            {
                "out": str(args.out),
                "scale": args.scale,
                "donning_spec_digest": donning.spec_digest(),
                "sessions": len(manifest.sessions),
                "seed": args.seed,
            }
        )
    )


if __name__ == "__main__":
    main()
