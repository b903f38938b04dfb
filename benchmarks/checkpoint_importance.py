"""Permutation importance of a trained checkpoint on the held-out sessions it recorded.

``twin reproduce importance`` scores the reproduction's own (small-scale) Transformer; this
scores any checkpoint, e.g. the shipped default trained at the paper's size, on the test
sessions of the dataset it was trained on (the split is in the checkpoint's record, and the
sessions must still be the ones it was trained with: their sha256 is checked). The score is
the paper's (Table II), the section shares those of ``twin reproduce importance``.

    python benchmarks/checkpoint_importance.py --checkpoint default --data DIR \
        [--stride 4] [--repeats 1] [--seed 0] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from twin import seeds
from twin.data.manifest import load_session, read_manifest
from twin.data.windows import WindowSet
from twin.errors import DatasetError
from twin.estimation.checkpoint import load_checkpoint
from twin.estimation.evaluate import session_keys_for
from twin.fmg.layout import load_layout
from twin.io import atomic_write_json
from twin.reproduce.importance import (
    PAPER_TABLE_II,
    permutation_scores,
    section_shares_pct,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="default")
    parser.add_argument("--data", type=Path, required=True, help="the checkpoint's dataset")
    parser.add_argument("--stride", type=int, default=4, help="test window stride")
    parser.add_argument("--repeats", type=int, default=1, help="permutations per sensor")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    torch.set_num_threads(1)
    ckpt = load_checkpoint(args.checkpoint)
    record = ckpt.record
    by_key = {e.key: e for e in read_manifest(args.data).sessions}
    trained_on = record["data"]["sessions_sha256"]
    hint = f"pass the dataset it was trained on ({record['data']['dir']})"
    try:
        test_keys = session_keys_for(ckpt, list(by_key), "test")
    except DatasetError as exc:
        sys.exit(f"{args.data}: {str(exc).split(';')[0]}; {hint}")
    for key in test_keys:
        if by_key[key].sha256 != trained_on[key]:
            sys.exit(
                f"{args.data}: session {key} is not the one checkpoint {args.checkpoint} "
                f"recorded (sha256 {trained_on[key][:12]}...); {hint}"
            )
    sessions = [load_session(args.data, by_key[k]) for k in test_keys]
    ws = WindowSet(sessions, ckpt.normaliser, ckpt.window, args.stride, ckpt.channels or None)
    t0 = time.perf_counter()
    rng = seeds.stream(args.seed, "importance")
    s = permutation_scores(ckpt, ws, rng, args.repeats, progress=False)
    score = np.asarray(s["score_pct"])
    sections = load_layout().section
    out = {
        "checkpoint": str(args.checkpoint),
        "data": str(args.data),
        "test_sessions": test_keys,
        "stride": args.stride,
        "repeats": args.repeats,
        "seed": args.seed,
        **s,
        "ranking": [int(i) + 1 for i in np.argsort(-score, kind="stable")],
        "section_share_pct": section_shares_pct(score, sections),
        "paper_section_share_pct": section_shares_pct(np.asarray(PAPER_TABLE_II), sections),
        "wrist_section_share_pct": section_shares_pct(np.asarray(s["wrist_pct"]), sections),
        "seconds": round(time.perf_counter() - t0, 1),
    }
    if args.out:
        atomic_write_json(args.out, out)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
