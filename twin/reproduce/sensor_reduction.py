"""``sensor-reduction``: retrain on the sensors above importance thresholds (Table III).

For each of the paper's thresholds (0.5 ... 2.5 %), the sensors whose importance score
(``importance``) is at or above it are kept and a new paper-config Transformer is trained
on only those channels (``TrainConfig.channels``), with the same data, split and epochs as
the full model, once per seed (``scale.model_seeds``, as ``table-models``); it is tested on
the same held-out sessions. Each row gives the mean over the seeds and their sd, so that
"error rises as sensors go" can be judged against the training draw's own spread. A
threshold that no sensor reaches keeps none and trains nothing (its row says so).
"""

from __future__ import annotations

import dataclasses
import itertools

import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from twin.reproduce.context import Context, Report, plus_minus
from twin.reproduce.importance import reference_scores
from twin.reproduce.scale import THRESHOLDS_PCT

NAME = "sensor-reduction"
#: Table III: threshold (%) -> (sensors retained, wrist mm, wrist sd, elbow mm, elbow sd).
PAPER_TABLE_III = {
    0.5: (28, 121, 66, 59, 34),
    1.0: (21, 127, 67, 64, 36),
    1.5: (14, 138, 78, 71, 41),
    2.0: (12, 140, 77, 72, 39),
    2.5: (11, 147, 81, 76, 42),
}


def retained(score_pct: np.ndarray, threshold_pct: float) -> list[int]:
    """0-based channels whose score is at or above the threshold, in channel order."""
    return [int(i) for i in np.flatnonzero(np.asarray(score_pct) >= threshold_pct)]


def _seed_tests(ctx: Context, keep: list[int], seeds: list[int]) -> list[dict]:
    """Test metrics of the Transformer on channels ``keep``, one per seed (all 32 channels:
    ``table-models``' cached Transformers)."""
    cfg = ctx.train_config()
    if len(keep) == 32:
        key = "transformer"
    else:
        key = "reduced-" + "-".join(str(c + 1) for c in keep)
        cfg = dataclasses.replace(cfg, channels=tuple(keep))
    return [
        {"seed": seed, **ctx.seeded(key, "transformer", cfg, seed)[1]["test"]} for seed in seeds
    ]


def monotone_within_sd(rows: list[dict], joint: str) -> dict:
    """Whether the error rises as sensors go, within the seeds' spread.

    Rows in order of fewer sensors; a step that keeps the same sensors is skipped. A step
    passes when the error falls by no more than the larger of the two rows' seed sds.

    Returns:
        ``monotone`` (bool) and ``largest_drop_mm``: the largest fall of the mean error
        from one sensor set to the next smaller one (0 when it only rises).
    """
    trained = [r for r in rows if r[f"{joint}_rmse_mm"] is not None]
    ok, drop = True, 0.0
    for prev, cur in itertools.pairwise(trained):
        if cur["sensors"] == prev["sensors"]:
            continue
        fall = prev[f"{joint}_rmse_mm"] - cur[f"{joint}_rmse_mm"]
        drop = max(drop, fall)
        sd = max(prev[f"{joint}_sd_over_seeds"], cur[f"{joint}_sd_over_seeds"])
        ok = ok and fall <= sd
    return {"monotone": ok, "largest_drop_mm": drop}


def run(ctx: Context) -> Report:
    """The models of each threshold, over the seeds; Table III beside the paper's."""
    score = np.asarray(reference_scores(ctx)["score_pct"])
    seeds = [ctx.seed + k for k in range(ctx.scale.model_seeds)]
    rows = [_row(None, list(range(32)), _seed_tests(ctx, list(range(32)), seeds))]
    bar = tqdm(THRESHOLDS_PCT, desc=NAME, unit="threshold", disable=not ctx.progress)
    for thr in bar:
        keep = retained(score, thr)
        bar.set_postfix(threshold=thr, sensors=len(keep))
        rows.append(_row(thr, keep, _seed_tests(ctx, keep, seeds) if keep else []))
    checks = {joint: monotone_within_sd(rows, joint) for joint in ("wrist", "elbow")}
    verdict = (
        "\nError rises as sensors go, within the seed sd: "
        + "; ".join(
            f"{j} {'yes' if c['monotone'] else 'no'} (largest fall {c['largest_drop_mm']:.0f} mm)"
            for j, c in checks.items()
        )
        + f" (means over {len(seeds)} seed(s)).\n"
    )
    return Report(
        name=NAME,
        title="Table III: sensor reduction (twin beside the paper)",
        markdown=markdown(rows, len(seeds)) + verdict,
        results={
            "rows": rows,
            "score_pct": score.tolist(),
            "seeds": seeds,
            "monotone_within_seed_sd": checks,
        },
        config={"thresholds_pct": list(THRESHOLDS_PCT), "model": "transformer"},
        figures={f"{NAME}.png": figure(rows)},
    )


def _row(threshold: float | None, keep: list[int], tests: list[dict]) -> dict:
    """One row: mean over the seeds' test RMSEs, their sd, and the mean per-window sd."""
    paper = PAPER_TABLE_III.get(threshold) if threshold is not None else None
    row: dict = {
        "threshold_pct": threshold,
        "sensors_retained": len(keep),
        "sensors": [c + 1 for c in keep],
        "seeds": tests,
        "paper": None,
    }
    for joint in ("wrist", "elbow"):
        rmse = np.array([t[f"{joint}_rmse_mm"] for t in tests])
        window_sd = np.array([t[f"{joint}_std_mm"] for t in tests])
        row[f"{joint}_rmse_mm"] = float(rmse.mean()) if tests else None
        row[f"{joint}_sd_over_seeds"] = float(rmse.std(ddof=1)) if len(tests) > 1 else 0.0
        row[f"{joint}_std_mm"] = float(window_sd.mean()) if tests else None
    if paper:
        n, w, ws, e, es = paper
        row["paper"] = {
            "sensors_retained": n,
            "wrist_rmse_mm": w,
            "wrist_std_mm": ws,
            "elbow_rmse_mm": e,
            "elbow_std_mm": es,
        }
    return row


def _cell(r: dict, joint: str) -> str:
    if r[f"{joint}_rmse_mm"] is None:
        return "-"
    return (
        f"{plus_minus(r[f'{joint}_rmse_mm'], r[f'{joint}_sd_over_seeds'])} "
        f"[{r[f'{joint}_std_mm']:.0f}]"
    )


def markdown(rows: list[dict], n_seeds: int) -> str:
    """Table III's layout, paper's numbers beside the twin's."""
    lines = [
        f"| threshold (%) | sensors retained | wrist (mm), mean +/- sd over {n_seeds} seed(s) "
        "[per-window sd] | elbow (mm) | paper retained | paper wrist | paper elbow |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        p = r["paper"]
        thr = "none (all 32)" if r["threshold_pct"] is None else f"{r['threshold_pct']}"
        ref = (
            f"{p['sensors_retained']} | {plus_minus(p['wrist_rmse_mm'], p['wrist_std_mm'])} | "
            f"{plus_minus(p['elbow_rmse_mm'], p['elbow_std_mm'])}"
            if p
            else "32 | 120 +/- 33 | 60 +/- 60"
        )
        lines.append(
            f"| {thr} | {r['sensors_retained']} | {_cell(r, 'wrist')} | {_cell(r, 'elbow')} | "
            f"{ref} |"
        )
    kept = [f"{r['threshold_pct']} %: {r['sensors']}" for r in rows if r["threshold_pct"]]
    return "\n".join(lines) + "\n\nSensors kept (1-based): " + "; ".join(kept) + ".\n"


def figure(rows: list[dict]):
    """Error against sensors retained, twin (bars: sd over seeds) and paper."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for joint, colour in (("elbow", "tab:blue"), ("wrist", "tab:orange")):
        pts = [
            (r["sensors_retained"], r[f"{joint}_rmse_mm"], r[f"{joint}_sd_over_seeds"])
            for r in rows
            if r[f"{joint}_rmse_mm"]
        ]
        n, err, sd = zip(*pts, strict=True)
        ax.errorbar(n, err, yerr=sd, fmt="o-", color=colour, capsize=3, label=f"{joint}, twin")
        ref = [(32, 60.0 if joint == "elbow" else 120.0)] + [
            (r["paper"]["sensors_retained"], r["paper"][f"{joint}_rmse_mm"])
            for r in rows
            if r["paper"]
        ]
        ax.plot(*zip(*ref, strict=True), "s--", color=colour, alpha=0.5, label=f"{joint}, paper")
    ax.set_xlabel("sensors retained")
    ax.set_ylabel("RMSE (mm)")
    ax.set_title("Error against the number of sensors kept")
    ax.legend()
    fig.tight_layout()
    return fig
