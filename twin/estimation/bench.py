"""Latency and throughput measurements of the estimators (used by ``twin bench`` and
``benchmarks/estimation_*.py``).

Latency is timed on windows of the simulated worn device's counts (one synthetic 'mixed'
session, :func:`device_windows`), the inputs the estimator meets in a trial, and again on
random counts drawn around the checkpoint's normaliser (mean + std * N(0, 1) per frame,
clipped to the ADC range): white noise that a model trained on smooth signals answers with
saturated attention, so the fast path's optimistic softmax falls back to its stable form
there (a worst case, reported beside). Throughput uses the device's windows. Without a
checkpoint (none trained yet), a paper-config TST initialised with the seed stands in,
with a normaliser of mean 512 and std 100 counts: timings do not depend on the weights.
"""

from __future__ import annotations

import itertools
import multiprocessing
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from twin.data.normalise import Normaliser
from twin.errors import CheckpointError
from twin.estimation import transformer
from twin.estimation.checkpoint import CHECKPOINTS_DIR, Checkpoint, load_checkpoint
from twin.estimation.fast import FastTST, gemm_rate_flops
from twin.estimation.onnx_export import export_onnx, onnx_session
from twin.estimation.reference import MvtsReferenceTST
from twin.estimation.registry import build_model
from twin.frames import ADC_MAX_COUNT, N_CHANNELS


@dataclass
class BenchModel:
    """The checkpoint measured and how it was obtained."""

    ckpt: Checkpoint
    label: str


def bench_model(checkpoint: str | Path | None, seed: int = 0) -> BenchModel:
    """The given checkpoint; else ``default`` if shipped; else a seeded untrained TST."""
    if checkpoint is not None:
        return BenchModel(load_checkpoint(checkpoint), str(checkpoint))
    if (CHECKPOINTS_DIR / "default").is_dir():
        return BenchModel(load_checkpoint("default"), "default")
    torch.manual_seed(seed)
    model = build_model("transformer", N_CHANNELS, 128).eval()
    normaliser = Normaliser(
        counts_mean=np.full(N_CHANNELS, 512.0),
        counts_std=np.full(N_CHANNELS, 100.0),
        pose_mean_m=np.zeros(6),
        pose_std_m=np.full(6, 0.1),
        n_samples=0,
    )
    ckpt = Checkpoint(model, "transformer", N_CHANNELS, 128, normaliser)
    return BenchModel(ckpt, f"untrained paper-config transformer (seed {seed})")


def random_counts(normaliser: Normaliser, shape: tuple[int, ...], seed: int) -> np.ndarray:
    """Counts around the normaliser's statistics, rounded and clipped to the ADC range."""
    z = np.random.default_rng(seed).standard_normal(shape)
    counts = normaliser.counts_mean + normaliser.counts_std * z
    return np.clip(np.rint(counts), 0, ADC_MAX_COUNT)


def device_windows(n_windows: int, window: int, seed: int, seconds: float = 30.0) -> np.ndarray:
    """Windows (n_windows, window, 32) of the simulated worn device's counts, float32.

    One session of ``seconds`` of synthetic 'mixed' motion through
    :class:`twin.fmg.device.SimulatedFsrDevice` (the reference wearer, donning drawn from
    ``seed``), cut into windows at evenly spaced starts.
    """
    from twin.fmg.device import SimulatedFsrDevice
    from twin.mocap.synthetic import RATE_HZ, generate_session
    from twin.seeds import derive

    device = SimulatedFsrDevice()
    n_frames = round(seconds * RATE_HZ)
    if n_frames < window:
        raise ValueError(f"{seconds} s of device frames is shorter than a {window}-frame window")
    motion = generate_session("mixed", n_frames, derive(seed, "motion", 0), device.kinematics)
    counts = device.record(motion, session=0, seed=seed).frames.counts
    starts = np.linspace(0, len(counts) - window, n_windows).astype(int)
    return np.stack([counts[s : s + window] for s in starts]).astype(np.float32)


#: Untimed calls before each latency path is timed.
WARMUP_CALLS = 50


def _percentiles_ms(times_s: list[float]) -> tuple[float, float]:
    p50, p99 = np.percentile(np.asarray(times_s) * 1000.0, [50, 99])
    return float(p50), float(p99)


def latency(
    checkpoint: str | Path | None = None, n: int = 2000, seed: int = 0, onnx_dir: Path | None = None
) -> dict[str, Any]:
    """Batch-1 latency on one thread: eager PyTorch (the project's model and the
    mvts_transformer-style reference, :mod:`twin.estimation.reference`), the fast path,
    and ONNX Runtime.

    Each path runs ``n`` windows after a warm-up, in this one process and run, cycling over
    64 windows of the simulated device (:func:`device_windows`, drawn with ``seed``). Eager
    and ONNX get pre-normalised tensors; the fast path takes raw counts (normaliser folded).
    The fast path is timed again on 64 random-count windows (the module docstring).

    Returns:
        ``eager_p50_ms``, ``eager_p99_ms``, ``fast_p50_ms``, ``fast_p99_ms``,
        ``onnx_p50_ms``, ``onnx_p99_ms``, ``reference_eager_p50_ms``,
        ``reference_eager_p99_ms``, ``threads`` (1), ``speedup_p50`` (against the
        project's eager model), ``speedup_vs_reference_p50``, ``n``,
        ``model``, ``fast_max_abs_diff_m`` (fast against eager over the windows),
        ``fast_cpu_p50_ms``, ``fast_cpu_p99_ms`` (the fast path's thread CPU time per
        window), ``flops_per_window``, ``gemm_gflops`` (one thread, float32, best of 50
        256-cubed matmuls), ``floor_ms`` (the one divided by the other), ``inputs``,
        ``seed``, ``fast_stable_share`` (share of the fast path's timed layer calls that
        fell back to the stable softmax) and the same on random counts:
        ``fast_random_p50_ms``, ``fast_random_p99_ms``, ``fast_random_stable_share``.
    """
    torch.set_num_threads(1)
    bm = bench_model(checkpoint, seed)
    ckpt = bm.ckpt
    if not isinstance(ckpt.model, transformer.Model):
        raise CheckpointError(f"bench latency times one Transformer, not {ckpt.name}")
    windows = device_windows(64, ckpt.window, seed)
    noise = random_counts(ckpt.normaliser, windows.shape, seed).astype(np.float32)
    x_norm = torch.from_numpy(ckpt.normaliser.counts(windows))
    fast = FastTST(ckpt.model, ckpt.normaliser)
    model = ckpt.model.eval()

    cpu_times: dict[int, list[float]] = {}

    def run(fn: Any) -> list[float]:
        for i in range(WARMUP_CALLS):
            fn(i % len(windows))
        times, cpu = [], []
        for i in range(n):
            c0, t0 = time.thread_time(), time.perf_counter()
            fn(i % len(windows))
            times.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
        cpu_times[id(fn)] = cpu
        return times

    reference = MvtsReferenceTST(model)
    with torch.inference_mode():
        eager_t = run(lambda i: model(x_norm[i : i + 1]))
        eager_out = ckpt.normaliser.pose_m(model(x_norm).numpy())
        reference_t = run(lambda i: reference(x_norm[i : i + 1]))
    fast_fn = lambda i: fast.forward(windows[i])  # noqa: E731

    def timed_with_stable_share(fn: Any) -> tuple[list[float], float]:
        calls_before = fast.n_stable_layer_calls
        times = run(fn)
        layer_calls = (n + WARMUP_CALLS) * len(fast.layers)
        return times, (fast.n_stable_layer_calls - calls_before) / layer_calls

    fast_t, stable_share = timed_with_stable_share(fast_fn)
    fast_cpu = cpu_times[id(fast_fn)]
    fast_out = np.stack([fast.forward(w) for w in windows])
    random_t, random_stable_share = timed_with_stable_share(lambda i: fast.forward(noise[i]))
    out: dict[str, Any] = {
        "model": bm.label,
        "threads": 1,
        "n": n,
        "inputs": "simulated device, synthetic:mixed",
        "seed": seed,
    }
    out["eager_p50_ms"], out["eager_p99_ms"] = _percentiles_ms(eager_t)
    out["fast_p50_ms"], out["fast_p99_ms"] = _percentiles_ms(fast_t)
    # On a machine shared with other jobs the wall time holds their time slices too; the
    # thread's CPU time does not.
    out["fast_cpu_p50_ms"], out["fast_cpu_p99_ms"] = _percentiles_ms(fast_cpu)
    out["reference_eager_p50_ms"], out["reference_eager_p99_ms"] = _percentiles_ms(reference_t)
    out["fast_stable_share"] = stable_share
    out["fast_random_p50_ms"], out["fast_random_p99_ms"] = _percentiles_ms(random_t)
    out["fast_random_stable_share"] = random_stable_share
    if onnx_dir is not None:
        session = onnx_session(export_onnx(model, Path(onnx_dir) / "model.onnx", ckpt.window))
        xs = x_norm.numpy()
        onnx_t = run(lambda i: session.run(["pose"], {"x": xs[i : i + 1]}))
        out["onnx_p50_ms"], out["onnx_p99_ms"] = _percentiles_ms(onnx_t)
    # The floor: the fast path's matmul FLOPs at this machine's one-thread GEMM rate.
    rate = gemm_rate_flops()
    out["flops_per_window"] = fast.flops()
    out["gemm_gflops"] = rate / 1e9
    out["floor_ms"] = 1000.0 * fast.flops() / rate
    out["speedup_p50"] = out["eager_p50_ms"] / out["fast_p50_ms"]
    out["speedup_vs_reference_p50"] = out["reference_eager_p50_ms"] / out["fast_p50_ms"]
    out["fast_max_abs_diff_m"] = float(np.abs(fast_out - eager_out).max())
    return out


def throughput(
    checkpoint: str | Path | None = None,
    threads: int = 2,
    n_windows: int = 4096,
    seed: int = 0,
    batch: int = 256,
) -> dict[str, Any]:
    """Offline windows per second on ``threads`` threads: eager batched, and the fast path.

    The windows are those of one simulated device session (:func:`device_windows`, one per
    start, as ``twin evaluate`` cuts a session). The fast path splits them into ``threads``
    parts, each on its own :class:`FastTST` in a forked worker process (one BLAS and torch
    thread each; Python threads would serialise on the GIL between the many small numpy
    calls) that inherits the windows, as ``twin evaluate --threads N`` does.

    Returns:
        ``eager_windows_per_s``, ``fast_windows_per_s``, ``threads``, ``n_windows``,
        ``batch``, ``model``, ``inputs``, ``seed``.
    """
    torch.set_num_threads(threads)
    bm = bench_model(checkpoint, seed)
    ckpt = bm.ckpt
    from twin.mocap.synthetic import RATE_HZ

    seconds = (n_windows + ckpt.window - 1) / RATE_HZ  # one window per start
    windows = device_windows(n_windows, ckpt.window, seed, seconds=seconds)
    x_norm = torch.from_numpy(ckpt.normaliser.counts(windows))
    model = ckpt.model.eval()
    with torch.inference_mode():
        model(x_norm[:batch])
        t0 = time.perf_counter()
        for i in range(0, n_windows, batch):
            model(x_norm[i : i + batch])
        eager_s = time.perf_counter() - t0
    out: dict[str, Any] = {
        "model": bm.label,
        "threads": threads,
        "n_windows": n_windows,
        "batch": batch,
        "inputs": "simulated device, synthetic:mixed",
        "seed": seed,
        "eager_windows_per_s": n_windows / eager_s,
    }
    if isinstance(model, transformer.Model):
        fast = FastTST(model, ckpt.normaliser)
        out["fast_windows_per_s"] = _fast_throughput(fast, windows, threads, batch)
    return out


# What forked workers of _fast_throughput read (set before the fork, inherited, not pickled).
_forked: tuple[FastTST, np.ndarray, int] | None = None


def _fast_part(bounds: tuple[int, int]) -> int:
    torch.set_num_threads(1)
    if _forked is None:
        raise RuntimeError("_fast_part runs in workers forked by _fast_throughput")
    fast, windows, batch = _forked  # each worker's own copy of the buffers
    for start in range(bounds[0], bounds[1], batch):
        fast.forward_batch(windows[start : min(start + batch, bounds[1])])
    return bounds[1] - bounds[0]


def _fast_throughput(fast: FastTST, windows: np.ndarray, workers: int, batch: int) -> float:
    """Windows/s of the fast path over ``workers`` forked processes (pool start excluded)."""
    global _forked
    _forked = (fast, windows, batch)
    edges = np.linspace(0, len(windows), workers + 1).astype(int)
    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            pool.map(_fast_part, [(0, 4)] * workers)  # warm up every worker
            t0 = time.perf_counter()
            done = pool.map(_fast_part, [(int(a), int(b)) for a, b in itertools.pairwise(edges)])
            return sum(done) / (time.perf_counter() - t0)
    finally:
        _forked = None
