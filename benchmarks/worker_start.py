"""What a fresh batch worker spends before its first trial, step by step, in this process:
the imports, the trial scene, the worn device's model, the estimator and the recorder.

A recording batch starts a fresh pool every 16 trials per worker (``RECORDING_WORKER_TASKS``),
so this is paid about once per 16 trials per worker. Uses only API that 825c586 already had,
so the same script times both trees.

Run:  cd /tmp && PYTHONPATH=TREE python TREE/benchmarks/worker_start.py
"""

from __future__ import annotations

import json
import time


def main() -> None:
    marks: dict[str, float] = {}
    t0 = time.perf_counter()
    import twin.hri.batch as batch

    marks["import_s"] = time.perf_counter() - t0
    t = time.perf_counter()
    batch._worker_init()
    marks["scene_s"] = time.perf_counter() - t
    from twin.hri.sensing import _device, _estimator

    t = time.perf_counter()
    _device()
    marks["device_s"] = time.perf_counter() - t
    t = time.perf_counter()
    _estimator("default")
    marks["estimator_s"] = time.perf_counter() - t
    t = time.perf_counter()
    import twin.record.trial  # noqa: F401

    marks["recorder_import_s"] = time.perf_counter() - t
    marks["total_s"] = time.perf_counter() - t0
    print(json.dumps({k: round(v, 2) for k, v in marks.items()}))


if __name__ == "__main__":
    main()
