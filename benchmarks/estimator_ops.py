"""Where one estimate's time goes on the fast path: each operation of an encoder layer and
the head timed alone, best of five, on one thread; then torch's fused attention on the same
heads, ``forward_batch`` against ``push``, and how often the optimistic softmax falls back
to the stable one on a real trial's frames.

The layer is the shipped default's first, run once on a window of the simulated worn
device's counts (``twin.estimation.bench.device_windows``), so its scores are in their
normal range; exp2 is timed on a fresh copy of those scores each call.

Run:  taskset -c 0 python benchmarks/estimator_ops.py
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable

import numpy as np
import torch
from torch.nn.functional import scaled_dot_product_attention

from twin.estimation.bench import device_windows
from twin.estimation.blas import single_blas_thread
from twin.estimation.checkpoint import load_checkpoint
from twin.estimation.fast import FastTST, flush_denormals


def best_us(fn: Callable[[], object], n: int = 200, repeats: int = 5) -> float:
    """Best mean microseconds per call of ``fn`` over ``repeats`` runs of ``n`` calls."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return round(best * 1e6, 1)


def stable_fallbacks(ckpt) -> str:
    """How many layer calls fell back to the stable softmax over the worn device's frames
    of blocking trial 0 (batch seed 0), as ``n of calls``."""
    from twin.hri.batch import trial_seed
    from twin.hri.sensing import trial_frames
    from twin.hri.trial import TrialConfig, TrialRunner

    config = TrialConfig("blocking", 0, trial_seed(0, "blocking", 0), "pause_resume")
    motion, _ = TrialRunner().motion_for(config)
    frames = trial_frames(motion, config.seed)
    fast = FastTST(ckpt.model, ckpt.normaliser)
    calls = 0
    for row in frames.counts[frames.ok]:
        if fast.push(row) is not None:
            calls += len(fast.layers)
    return f"{fast.n_stable_layer_calls} of {calls}"


def main() -> None:
    ckpt = load_checkpoint("default")
    fast = FastTST(ckpt.model, ckpt.normaliser)
    counts = device_windows(1, fast.window + 64, seed=0)[0]
    out: dict[str, float | str] = {}
    with single_blas_thread(), flush_denormals(), np.errstate(over="ignore", invalid="ignore"):
        for row in counts:
            fast.push(row)
        out["push_us"] = best_us(lambda: fast.push(counts[-1]))
        layer, x = fast.layers[0], fast._x.copy()
        d, dh = layer.d, layer.dh
        np.matmul(layer.w_qkv, x, out=layer.qkv)
        q = layer._per_head(layer.qkv[:d], dh)
        k_t = layer._per_head(layer.qkv[d : 2 * d], dh).transpose(0, 1, 3, 2)
        v = layer._per_head(layer.qkv[2 * d :], dh + 1)
        np.matmul(k_t, q, out=layer.scores)
        scores = layer.scores.copy()
        scores_t = torch.from_numpy(layer.scores)

        def exp2_fresh() -> None:
            np.copyto(layer.scores, scores)
            scores_t.exp2_()

        # The alternatives exp2 replaced (scores in log2 units: exp's values differ, its
        # cost does not).
        def torch_exp_fresh() -> None:
            np.copyto(layer.scores, scores)
            scores_t.exp_()

        def numpy_exp_fresh() -> None:
            np.copyto(layer.scores, scores)
            np.exp(layer.scores, out=layer.scores)

        def numpy_exp2_fresh() -> None:
            np.copyto(layer.scores, scores)
            np.exp2(layer.scores, out=layer.scores)

        out["qkv_us"] = best_us(lambda: np.matmul(layer.w_qkv, x, out=layer.qkv))
        out["scores_us"] = best_us(lambda: np.matmul(k_t, q, out=layer.scores))
        out["copy_scores_us"] = best_us(lambda: np.copyto(layer.scores, scores))
        out["torch_exp_with_copy_us"] = best_us(torch_exp_fresh)
        out["numpy_exp_with_copy_us"] = best_us(numpy_exp_fresh)
        out["numpy_exp2_with_copy_us"] = best_us(numpy_exp2_fresh)
        out["exp2_with_copy_us"] = best_us(exp2_fresh)
        exp2_fresh()
        out["values_us"] = best_us(lambda: np.matmul(v, layer.scores, out=layer.av))
        heads = layer._per_head(layer.heads[:d], dh)
        out["divide_us"] = best_us(
            lambda: np.divide(layer.av[:, :, :dh], layer.av[:, :, dh:], out=heads)
        )
        out["output_us"] = best_us(lambda: np.matmul(layer.w_o, layer.heads, out=layer.y))
        out["ffn1_us"] = best_us(lambda: np.matmul(layer.w_1, x, out=layer.ff[:-1]))
        out["ffn2_us"] = best_us(lambda: np.matmul(layer.w_2, layer.ff, out=layer.y))
        out["layer_us"] = best_us(lambda: layer(x.copy()))
        out["head_us"] = best_us(lambda: fast._head_mlp(fast._feat))
        # torch's fused attention on the same heads (queries, keys, values: (1, 8, 128, 4)).
        qkv_t = torch.from_numpy(layer.qkv)
        nh = layer.nh

        def heads_of(rows: torch.Tensor, n: int) -> torch.Tensor:
            return rows.reshape(nh, n, -1)[:, :dh].transpose(1, 2)[None]

        tq, tk = heads_of(qkv_t[:d], dh), heads_of(qkv_t[d : 2 * d], dh)
        tv = heads_of(qkv_t[2 * d :], dh + 1)
        out["sdpa_strided_us"] = best_us(
            lambda: scaled_dot_product_attention(tq, tk, tv, scale=1.0)
        )
        cq, ck, cv = tq.contiguous(), tk.contiguous(), tv.contiguous()
        out["sdpa_contiguous_us"] = best_us(
            lambda: scaled_dot_product_attention(cq, ck, cv, scale=1.0)
        )
    out["stable_fallbacks_on_a_trial"] = stable_fallbacks(ckpt)
    windows = np.stack([counts[i : i + fast.window] for i in range(64)])
    out["forward_batch_us_per_window"] = round(
        best_us(lambda: fast.forward_batch(windows), n=2, repeats=3) / len(windows), 1
    )
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
