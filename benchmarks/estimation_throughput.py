"""Offline evaluation throughput (windows/s) on random input: eager batched vs fast path.

``python benchmarks/estimation_throughput.py --threads 2`` (both cores) and
``taskset -c 0 python benchmarks/estimation_throughput.py --threads 1``.
Goal (issue 5): >= 5,000 windows/s on 2 cores.
"""

from __future__ import annotations

import argparse
import json

from twin.estimation.bench import throughput


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--windows", type=int, default=4096)
    args = parser.parse_args()
    result = throughput(args.checkpoint, args.threads, args.windows)
    result["goal_5000_per_s_met"] = result.get("fast_windows_per_s", 0.0) >= 5000.0
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
