"""``table-models``: the paper's Table I (RMSE of elbow and wrist, inference time) on the twin.

Every model of the registry is trained with the same data, split and epochs (the paper's
five first, then the modern ones), once per seed (``scale.model_seeds``: 3 at the small
and paper scales), and evaluated on the same held-out sessions with windows of stride 1.
Errors are the RMSE of the Euclidean joint error, mean +/- sd over the seeds, with the
per-window standard deviation of that error (the paper's "60 +/- 60") beside it. Inference time is
the median of batch-1 eager PyTorch calls on one thread (the paper's "mean inference time
for a single prediction", on a GPU there); the Transformer's numpy fast path is given too.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import torch
from tqdm import tqdm

from twin.estimation import transformer
from twin.estimation.checkpoint import Checkpoint
from twin.estimation.fast import FastTST
from twin.reproduce.context import Context, Report

NAME = "table-models"
#: Registry name -> the paper's name, Table I models first.
MODELS = {
    "fcnn": "FC-NN",
    "cnn1d": "1DCNN",
    "dlinear": "DLinear",
    "cnn_lstm": "CNN-LSTM",
    "transformer": "Transformer",
    "tsmixer": "TSMixer",
    "itransformer": "iTransformer",
    "ridge": "ridge (window features)",
}
#: Table I: (elbow RMSE, elbow sd, wrist RMSE, wrist sd) in mm, inference ms.
PAPER_TABLE_I: dict[str, tuple[float, float, float, float, float]] = {
    "fcnn": (73, 60, 143, 33, 0.37),
    "cnn1d": (71, 55, 140, 55, 0.27),
    "dlinear": (81, 80, 153, 80, 5.7),
    "cnn_lstm": (67, 65, 138, 65, 0.88),
    "transformer": (60, 60, 120, 33, 1.3),
}


def inference_ms(ckpt: Checkpoint, calls: int, seed: int) -> dict[str, float]:
    """Median batch-1 latency (ms) on one thread: eager, and the fast path for the TST."""
    torch.set_num_threads(1)
    rng = np.random.default_rng(seed)
    x = torch.from_numpy(rng.standard_normal((1, ckpt.window, ckpt.n_channels)).astype(np.float32))
    model = ckpt.model.eval()

    def median_ms(fn) -> float:
        for _ in range(3):
            fn()
        times = []
        for _ in range(calls):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return float(np.median(times) * 1000.0)

    with torch.inference_mode():
        out = {"eager_ms": median_ms(lambda: model(x))}
    if isinstance(model, transformer.Model):
        fast = FastTST(model, ckpt.normaliser)
        n = ckpt.normaliser
        counts = (n.counts_mean + n.counts_std * x.numpy()[0]).astype(np.float64)[None]
        out["fast_ms"] = median_ms(lambda: fast.forward_batch(counts))
    return out


def run(ctx: Context) -> Report:
    """Trains and evaluates every model with ``scale.model_seeds`` seeds (same data and
    split); the Table I layout beside the paper's numbers."""
    seeds = [ctx.seed + k for k in range(ctx.scale.model_seeds)]
    rows: list[dict[str, Any]] = []
    bar = tqdm(
        [(m, s) for m in MODELS for s in seeds], desc=NAME, unit="model", disable=not ctx.progress
    )
    runs: dict[str, list[dict]] = {m: [] for m in MODELS}
    for name, seed in bar:
        bar.set_postfix(model=name, seed=seed)
        t0 = time.perf_counter()
        ckpt, metrics = ctx.seeded(name, name, ctx.train_config(name), seed)
        test = metrics["test"]
        run_row: dict[str, Any] = {k: float(test[k]) for k in _METRICS}
        run_row["seed"] = seed
        run_row["n_windows"] = int(test["n_windows"])
        run_row["epochs_run"] = (
            ckpt.record.get("phases", {}).get("supervised", {}).get("epochs_run")
        )
        run_row["seconds"] = time.perf_counter() - t0
        if seed == ctx.seed:
            run_row["latency"] = inference_ms(ckpt, ctx.scale.latency_calls, ctx.seed)
        runs[name].append(run_row)
    for name, per_seed in runs.items():
        row: dict[str, Any] = {"model": name, "paper_name": MODELS[name], "seeds": per_seed}
        for k in _METRICS:
            values = np.array([r[k] for r in per_seed])
            row[k] = float(values.mean())
            row[f"{k}_sd_over_seeds"] = float(values.std(ddof=1)) if len(values) > 1 else 0.0
        lat = per_seed[0]["latency"]
        row["inference_ms"] = lat["eager_ms"]
        row["fast_inference_ms"] = lat.get("fast_ms")
        row["test_windows"] = per_seed[0]["n_windows"]
        row["paper"] = _paper_row(name)
        rows.append(row)
    best = min(rows, key=lambda r: r["wrist_rmse_mm"])["model"]
    tst = next(r for r in rows if r["model"] == "transformer")
    paper_baselines = [r for r in rows if r["model"] in PAPER_TABLE_I and r is not tst]
    beats = {
        joint: all(tst[f"{joint}_rmse_mm"] < r[f"{joint}_rmse_mm"] for r in paper_baselines)
        for joint in ("elbow", "wrist")
    }
    verdict = (
        f"\nLowest wrist RMSE on the twin: {MODELS[best]}. The Transformer beats every paper "
        f"baseline on the elbow: {'yes' if beats['elbow'] else 'no'}; on the wrist: "
        f"{'yes' if beats['wrist'] else 'no'} (means over {len(seeds)} seed(s)).\n"
    )
    return Report(
        name=NAME,
        title="Table I: models (twin beside the paper)",
        markdown=markdown(rows, len(seeds)) + verdict,
        results={
            "rows": rows,
            "best_wrist_model": best,
            "seeds": seeds,
            "transformer_beats_paper_baselines": beats,
        },
        config={
            # The recipe every model shares, and what the Transformer adds to it.
            "train_config": dataclasses.asdict(ctx.train_config("baseline")),
            "transformer_model": ctx.train_config().model,
            "models": list(MODELS),
        },
        figures={f"{NAME}.png": figure(rows)},
    )


#: Test metrics averaged over seeds.
_METRICS = ("elbow_rmse_mm", "elbow_std_mm", "wrist_rmse_mm", "wrist_std_mm")


def _paper_row(name: str) -> dict | None:
    if name not in PAPER_TABLE_I:
        return None
    e, es, w, ws, ms = PAPER_TABLE_I[name]
    return {
        "elbow_rmse_mm": e,
        "elbow_std_mm": es,
        "wrist_rmse_mm": w,
        "wrist_std_mm": ws,
        "inference_ms": ms,
    }


def markdown(rows: list[dict], n_seeds: int) -> str:
    """The Table I layout, paper's numbers beside the twin's.

    The twin's cells are the RMSE's mean +/- its sd over the seeds, then (in brackets) the
    per-window sd of the Euclidean error, the paper's "+/-".
    """
    lines = [
        f"Twin: RMSE mean +/- sd over {n_seeds} seed(s) [per-window sd of the error]; "
        "paper: RMSE +/- per-window sd.",
        "",
        "| model | elbow RMSE (mm) | wrist RMSE (mm) | inference (ms) | paper elbow | "
        "paper wrist | paper inference (ms) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        p = r["paper"]
        fast = f" (fast path {r['fast_inference_ms']:.2f})" if r["fast_inference_ms"] else ""
        ref = (
            (
                f"{p['elbow_rmse_mm']:.0f} +/- {p['elbow_std_mm']:.0f} | "
                f"{p['wrist_rmse_mm']:.0f} +/- {p['wrist_std_mm']:.0f} | {p['inference_ms']}"
            )
            if p
            else "- | - | -"
        )
        cells = [
            f"{r[f'{j}_rmse_mm']:.0f} +/- {r[f'{j}_rmse_mm_sd_over_seeds']:.0f} "
            f"[{r[f'{j}_std_mm']:.0f}]"
            for j in ("elbow", "wrist")
        ]
        lines.append(
            f"| {r['paper_name']} | {cells[0]} | {cells[1]} | "
            f"{r['inference_ms']:.2f}{fast} | {ref} |"
        )
    return "\n".join(lines) + "\n"


def figure(rows: list[dict]):
    """Grouped bars: elbow and wrist RMSE per model, twin (solid) and paper (hatched)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=False)
    x = np.arange(len(rows))
    for ax, joint in zip(axes, ("elbow", "wrist"), strict=True):
        twin = [r[f"{joint}_rmse_mm"] for r in rows]
        sd = [r[f"{joint}_rmse_mm_sd_over_seeds"] for r in rows]
        paper = [r["paper"][f"{joint}_rmse_mm"] if r["paper"] else np.nan for r in rows]
        ax.bar(x - 0.2, twin, 0.4, yerr=sd, capsize=3, label="twin")
        ax.bar(x + 0.2, paper, 0.4, hatch="//", color="0.8", edgecolor="0.4", label="paper")
        ax.set_xticks(x, [r["paper_name"].split(" ")[0] for r in rows], rotation=30)
        ax.set_ylabel(f"{joint} RMSE (mm)")
        ax.set_title(f"{joint}: RMSE, mean +/- sd over seeds")
    axes[0].legend()
    fig.tight_layout()
    return fig
