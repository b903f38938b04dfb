"""Start-up: wall seconds from launching ``twin`` to its exit, per sub-command.

Each case is a fresh process, so imports are paid in full. The cases are ``twin --help``
(it lists every command, so it imports every stage), each stage's ``--help``, and two
refusals of a bad argument (issue 20 asks for them within 60 s on a loaded machine). The
median over ``--repeat`` runs is reported.

    python benchmarks/startup.py --repeat 3

Figures: BENCHMARKS.md ``## Start-up``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import time

from twin.cli import COMMANDS

#: Refusals: (label, arguments, exit code expected).
REFUSALS = (
    (
        "fmg simulate --seconds nan",
        ["fmg", "simulate", "--motion", "synthetic:mixed", "--seconds", "nan", "--out", "x.npz"],
        2,
    ),
    (
        "trials run --policy ../x",
        ["trials", "run", "--scenario", "blocking", "--policy", "../x", "--out", "x"],
        2,
    ),
)


def time_command(argv: list[str], expect: int) -> float:
    """Wall seconds of one ``twin ARGV`` run.

    Raises:
        RuntimeError: it exited with another code than ``expect``.
    """
    exe = shutil.which("twin")
    if exe is None:
        raise RuntimeError("the twin command is not on PATH (pip install -e .)")
    t0 = time.perf_counter()
    done = subprocess.run([exe, *argv], capture_output=True, text=True, env=os.environ.copy())
    wall = time.perf_counter() - t0
    if done.returncode != expect:
        raise RuntimeError(f"twin {' '.join(argv)}: exit {done.returncode}\n{done.stderr[-2000:]}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="Print the result as JSON only.")
    args = parser.parse_args()
    cases: list[tuple[str, list[str], int]] = [("--help", ["--help"], 0)]
    cases += [(f"{name} --help", [name, "--help"], 0) for name in sorted(COMMANDS)]
    cases += list(REFUSALS)
    result = {}
    for label, argv, expect in cases:
        walls = [time_command(argv, expect) for _ in range(args.repeat)]
        result[label] = round(statistics.median(walls), 2)
        if not args.json:
            print(f"twin {label}: {result[label]:.2f} s", flush=True)
    load = os.getloadavg()[0]
    print(
        json.dumps({"repeat": args.repeat, "load_average_1min": round(load, 2), "wall_s": result})
    )


if __name__ == "__main__":
    main()
