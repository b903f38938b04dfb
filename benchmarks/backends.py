"""Scale-out backends: trials per minute (local vs Ray), sessions per minute, Ray overhead.

Run:  python benchmarks/backends.py --trials 6 --workers 2 [--ray-first]
      python benchmarks/backends.py --skip-trials --skip-sessions --tune-trials 0   (overhead)

Measures on this machine, the same work on both backends into fresh folders:
- a trial batch (blocking scenario, the oracle policy, W workers): trials per minute, the
  pool's start (worker spawn, scene build) included for both backends; the local Ray
  runtime's own start (``ray.init``) is timed apart;
- a dataset build (user ``train``, S sessions of M samples): sessions per minute;
- ``twin tune`` of the Transformer, T trials on a tiny dataset (4 sessions of 400 samples,
  H=32, 4 epochs): trials per minute, where Ray Tune's per-trial start shows;
- with ``--warm-trials N``: N trials in this process, a spawned worker and a Ray worker,
  each already warm (scene built), one after another;
- the scheduling overhead per unit: a no-op unit through ``map_units`` alone (Ray: a task
  round trip; local: a call in this process), in calls of W units (local: a fresh process
  pool per call), and many in flight at once.
The load average is printed: other processes sharing the cores slow both backends alike.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from twin.backends import map_units


def noop(i: int) -> int:
    return i


def bench_trials(n: int, workers: int, backend: str) -> dict:
    from twin.hri.batch import BatchSpec, run_batch

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summaries = run_batch(
            BatchSpec("blocking", n, "oracle", 0), Path(tmp), workers, None, backend
        )
        wall = time.perf_counter() - t0
    run_s = sum(s["wall_time_s"] for s in summaries)
    return {
        "trials": n,
        "wall_s": round(wall, 1),
        "trials_per_min": round(n / wall * 60, 2),
        "trial_run_s_mean": round(run_s / n, 2),
        # What the batch spent outside the trials themselves, per worker: process start,
        # imports, the scene build, scheduling.
        "outside_trials_s": round(wall - run_s / min(workers, n), 1),
    }


def bench_sessions(n: int, samples: int, workers: int, backend: str) -> dict:
    from twin.data.build import build_dataset

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        build_dataset(
            Path(tmp), ["train"], n, samples, 0, workers=workers, progress=False, backend=backend
        )
        wall = time.perf_counter() - t0
    return {
        "sessions": n,
        "samples": samples,
        "wall_s": round(wall, 1),
        "sessions_per_min": round(n / wall * 60, 2),
    }


def bench_overhead(backend: str, workers: int, n: int) -> dict:
    """A no-op unit through map_units: alone, a call of ``workers`` units, many in flight."""
    map_units(noop, [(i,) for i in range(2 * workers)], backend, workers=workers)  # warm
    calls = max(1, n // 8)

    def per_unit_ms(units_per_call: int, repeats: int) -> float:
        t0 = time.perf_counter()
        for _ in range(repeats):
            map_units(noop, [(i,) for i in range(units_per_call)], backend, workers=workers)
        return round((time.perf_counter() - t0) / (repeats * units_per_call) * 1e3, 3)

    return {
        "one_unit_call_ms": per_unit_ms(1, calls),
        f"call_of_{workers}_units_ms_per_unit": per_unit_ms(workers, calls),
        f"{n}_units_in_flight_ms_per_unit": per_unit_ms(n, 1),
    }


def warm_trial_s(n: int) -> list[float]:
    """Seconds per trial in the calling process, once its scene is built."""
    from twin.hri import batch

    if batch._RUNNER is None:
        batch._worker_init()
    spec = batch.BatchSpec("blocking", n, "oracle", 0)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for c in spec.configs():
            t0 = time.perf_counter()
            batch._run_one(c, tmp, spec)
            times.append(round(time.perf_counter() - t0, 2))
    return times


class WarmWorker:
    """One Ray worker process kept for the warm-trial comparison (a Ray actor)."""

    def trial_s(self, n: int) -> list[float]:
        return warm_trial_s(n)


def bench_warm(n: int) -> dict:
    """The same n trials, after a warm-up, in this process, a spawned worker and Ray's."""
    import ray

    actor = ray.remote(num_cpus=1)(WarmWorker).remote()
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
        where = {
            "in_process": warm_trial_s,
            "spawned_worker": lambda k: pool.submit(warm_trial_s, k).result(),
            "ray_worker": lambda k: ray.get(actor.trial_s.remote(k)),
        }
        for run in where.values():
            run(1)  # the scene is built once per process
        return {f"warm_trial_s_{name}": run(n) for name, run in where.items()}


TUNE_BASE = {"window": 32, "train_stride": 16, "val_stride": 16, "epochs": 4, "pretrain_epochs": 1}


def bench_tune(data: Path, n: int, workers: int, backend: str) -> dict:
    """``twin tune`` of the Transformer on a tiny dataset: per-trial cost of each backend."""
    from twin.estimation.tune import tune_model

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base.json"
        base.write_text(json.dumps(TUNE_BASE))
        t0 = time.perf_counter()
        r = tune_model(
            "transformer", data, n, Path(tmp) / "out", 0, base, backend, None, workers, False
        )
        wall = time.perf_counter() - t0
    return {
        "tune_trials": n,
        "wall_s": round(wall, 1),
        "tune_trials_per_min": round(n / wall * 60, 1),
        "stopped_early": sum(t["stopped_early"] for t in r["trials"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--sessions", type=int, default=4)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--noop-units", type=int, default=400)
    ap.add_argument("--skip-trials", action="store_true")
    ap.add_argument("--skip-sessions", action="store_true")
    ap.add_argument("--tune-trials", type=int, default=4, help="0: no tuning benchmark")
    ap.add_argument("--ray-first", action="store_true", help="run the Ray backend first")
    ap.add_argument(
        "--warm-trials", type=int, default=0, help="also time N trials in warm processes"
    )
    args = ap.parse_args()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    result: dict = {"workers": args.workers, "cpus": len(os.sched_getaffinity(0))}
    result["load_avg_before"] = [round(x, 2) for x in os.getloadavg()]

    tmp = tempfile.TemporaryDirectory()
    tune_data = Path(tmp.name) / "tune_data"
    if args.tune_trials:
        from twin.data.build import build_dataset

        build_dataset(tune_data, ["train"], 4, 400, 3, progress=False)

    def run(backend: str) -> None:
        if not args.skip_trials:
            result[f"trials_{backend}"] = bench_trials(args.trials, args.workers, backend)
        if not args.skip_sessions:
            result[f"sessions_{backend}"] = bench_sessions(
                args.sessions, args.samples, args.workers, backend
            )
        if args.tune_trials:
            result[f"tune_{backend}"] = bench_tune(
                tune_data, args.tune_trials, args.workers, backend
            )
        result[f"overhead_{backend}"] = bench_overhead(backend, args.workers, args.noop_units)

    def run_ray() -> None:
        t0 = time.perf_counter()
        ray.init(
            address="local", num_cpus=args.workers, include_dashboard=False, log_to_driver=False
        )
        result["ray_init_s"] = round(time.perf_counter() - t0, 2)
        try:
            run("ray")
            if args.warm_trials:
                result["warm"] = bench_warm(args.warm_trials)
        finally:
            ray.shutdown()

    for step in (
        (run_ray, lambda: run("local")) if args.ray_first else (lambda: run("local"), run_ray)
    ):
        step()
    tmp.cleanup()
    result["load_avg_after"] = [round(x, 2) for x in os.getloadavg()]
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
