"""Trial batch throughput: N trials with recordings on W workers, and `twin demo` wall time.

Run:  python benchmarks/trials.py --trials 120 --policy oracle --workers 2 [--out DIR]
      python benchmarks/trials.py --demo
Goals: 120 estimator-driven trials with recordings <= 5 min on 2 cores; `twin demo` <= 90 s
(issue 16). The batches are those of ``twin trials run --seed 0`` (half blocking, half
natural), so with ``--out DIR`` the run is also a Table IV run (``twin trials report DIR``).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from twin.hri.batch import BatchSpec, run_batches
from twin.record.trial import record_trial


def bench_batch(trials: int, policy: str, workers: int, rerun: bool, out: Path | None) -> dict:
    half = trials // 2
    specs = [BatchSpec(s, half, policy, 0, "default", rerun) for s in ("blocking", "natural")]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) if out is None else out
        if out is not None and out.exists() and any(out.iterdir()):
            raise SystemExit(f"{out}: not empty (a resumed batch would not be timed)")
        t0 = time.perf_counter()
        summaries = run_batches(specs, folder, workers, recorder=record_trial if rerun else None)
        wall = time.perf_counter() - t0
        rrd_mb = sum(p.stat().st_size for p in folder.glob("recordings/*.rrd")) / 1e6
    outcomes = [s["outcome"] for s in summaries]
    return {
        "trials": len(summaries),
        "policy": policy,
        "workers": workers,
        "recordings": rerun,
        "wall_s": round(wall, 1),
        "trials_per_min": round(len(summaries) / wall * 60, 1),
        "recordings_mb": round(rrd_mb, 1),
        "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
    }


def bench_demo(workers: int) -> dict:
    from twin.hri.demo import run_demo

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_demo(Path(tmp), workers=workers, recorder=record_trial)
        return {"demo_wall_s": round(time.perf_counter() - t0, 1), "workers": workers}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=120)
    ap.add_argument("--policy", default="oracle")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--no-rerun", action="store_true")
    ap.add_argument("--demo", action="store_true", help="time `twin demo` instead")
    ap.add_argument("--out", type=Path, help="keep the batch folder here (empty or new)")
    args = ap.parse_args()
    result = (
        bench_demo(args.workers)
        if args.demo
        else bench_batch(args.trials, args.policy, args.workers, not args.no_rerun, args.out)
    )
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
