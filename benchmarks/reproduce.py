"""Wall and CPU time of ``twin reproduce all`` at a scale, per experiment, in a fresh folder.

Goals (issue 9): every experiment of ``--scale small`` finishes in minutes; ``--scale tiny``
(the CI smoke run) well under 3 minutes in all. With ``--compare DIR`` (an earlier run's output)
it also checks that the same seed gives the same results, timings aside.
``taskset -c 0 python benchmarks/reproduce.py --scale small``.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

from twin.reproduce.runner import EXPERIMENTS, reproduce

#: Result keys that are timings, which no rerun repeats.
TIMING_KEYS = {"seconds", "inference_ms", "fast_inference_ms"}


def _without_timings(x):
    if isinstance(x, dict):
        return {k: _without_timings(v) for k, v in x.items() if k not in TIMING_KEYS}
    if isinstance(x, list):
        return [_without_timings(v) for v in x]
    return x


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)  # the trials' worker processes
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scale", default="small")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="output folder (fresh temp)")
    parser.add_argument("--compare", type=Path, default=None, help="an earlier run's folder")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="reproduce-"))
    print(f"| experiment | wall (s) | CPU (s) | same results as {args.compare or '-'} |")
    print("| --- | --- | --- | --- |")
    total_wall, total_cpu = 0.0, 0.0
    for name in EXPERIMENTS:
        t0, c0 = time.perf_counter(), _cpu_s()
        done = reproduce(name, out, args.scale, args.seed, progress=False)[name]
        wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
        total_wall, total_cpu = total_wall + wall, total_cpu + cpu
        same = "-"
        if args.compare is not None:
            old = json.loads((args.compare / f"{name}.json").read_text())["results"]
            new = json.loads(json.dumps(done["results"]))
            same = "yes" if _without_timings(old) == _without_timings(new) else "NO"
        print(f"| {name} | {wall:.0f} | {cpu:.0f} | {same} |")
    print(f"| all | {total_wall:.0f} | {total_cpu:.0f} | |")
    print(f"outputs in {out}")


if __name__ == "__main__":
    main()
