"""``importance``: permutation feature importance of each FSR (the paper's Table II).

The paper's score: ``E_i = (e_i - e) / e x 100 %`` with ``e`` the mean error of the
unpermuted model and ``e_i`` the mean error with sensor ``i`` permuted, averaged over the
elbow and the wrist. Here the model is the run's Transformer (``table-models``), the errors
are mean Euclidean errors on the held-out sessions, and permuting sensor ``i`` gives each
test window sensor ``i``'s whole 128-sample trace from another test window (one random
permutation of the windows), so the trace keeps its own time course but loses its
relation to the pose and to the other 31 sensors.
"""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from twin import seeds
from twin.data.manifest import load_session, read_manifest
from twin.data.windows import WindowSet
from twin.estimation.checkpoint import Checkpoint
from twin.estimation.evaluate import predict_windows
from twin.fmg.layout import load_layout
from twin.fmg.plots import _draw_views
from twin.io import atomic_write_json
from twin.reproduce.context import Context, Report

NAME = "importance"
#: Table II: importance score (%) of sensors 1..32.
PAPER_TABLE_II = (
    1.39, 4.93, 12.82, 0.99, 3.37, 7.88, 0.5, 5.88,
    9.52, 4.94, 0.89, 1.25, 0.07, 0.01, 0.66, 1.58,
    0.99, 2.36, 1.63, 6.49, 8.23, 1.07, 0.94, 4.65,
    0.62, 1.18, 1.07, 1.16, 1.11, 0.91, 0.49, 13.35,
)  # fmt: skip


class PermutedWindows:
    """A :class:`WindowSet` view with one channel's traces taken from other windows.

    Args:
        windows: the test windows.
        channel: 0-based input channel to permute.
        order: a permutation of the window indices (window w gets the trace of order[w]).
    """

    def __init__(self, windows: WindowSet, channel: int, order: np.ndarray) -> None:
        self.windows, self.channel, self.order = windows, channel, order
        self.x = windows.x

    def __len__(self) -> int:
        return len(self.windows)

    def batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y = self.windows.batch(idx)
        donor, _ = self.windows.batch(self.order[np.asarray(idx)])
        x[:, :, self.channel] = donor[:, :, self.channel]
        return x, y


def section_shares_pct(score_pct: np.ndarray, sections: tuple[str, ...]) -> dict[str, float]:
    """Each device section's share (%) of the positive importance.

    A negative score (permuting the sensor helped, i.e. noise) counts as zero, so the
    shares add to 100 %.

    Args:
        score_pct: importance score of each sensor.
        sections: the section of each sensor (:attr:`FsrLayout.section`).
    """
    positive = np.clip(np.asarray(score_pct, dtype=float), 0.0, None)
    total = positive.sum()
    section = np.array(sections)
    return {
        name: float(100.0 * positive[section == name].sum() / total) if total else 0.0
        for name in dict.fromkeys(sections)  # first-seen order
    }


def mean_errors_mm(ckpt: Checkpoint, windows) -> np.ndarray:
    """Mean Euclidean error (mm) of the elbow and the wrist, (2,)."""
    pred, true, _ = predict_windows(ckpt, windows)
    err = np.linalg.norm((pred - true).reshape(-1, 2, 3), axis=2) * 1000.0
    return err.mean(axis=0)


def test_windows(ctx: Context, ckpt: Checkpoint, stride: int) -> WindowSet:
    """The reference split's test windows at ``stride`` under the checkpoint's normaliser."""
    data_dir = ctx.reference_data()
    manifest = read_manifest(data_dir)
    by_key = {e.key: e for e in manifest.sessions}
    sessions = [load_session(data_dir, by_key[k]) for k in ctx.reference_split().test]
    return WindowSet(sessions, ckpt.normaliser, ckpt.window, stride, ckpt.channels or None)


def permutation_scores(
    ckpt: Checkpoint, ws: WindowSet, rng: np.random.Generator, repeats: int, progress: bool
) -> dict:
    """Importance of every input channel of ``ckpt`` on ``ws``: per joint and averaged (the
    paper's score), each the mean over ``repeats`` random permutations."""
    base = mean_errors_mm(ckpt, ws)
    n_ch = ckpt.n_channels
    per_joint = np.zeros((n_ch, 2))
    bar = tqdm(range(n_ch), desc=NAME, unit="sensor", disable=not progress)
    for i in bar:
        for _ in range(repeats):
            e_i = mean_errors_mm(ckpt, PermutedWindows(ws, i, rng.permutation(len(ws))))
            per_joint[i] += (e_i - base) / base * 100.0
    per_joint /= repeats
    return {
        "base_error_mm": {"elbow": float(base[0]), "wrist": float(base[1])},
        "windows": len(ws),
        "elbow_pct": per_joint[:, 0].tolist(),
        "wrist_pct": per_joint[:, 1].tolist(),
        "score_pct": per_joint.mean(axis=1).tolist(),
    }


def scores(ctx: Context, ckpt: Checkpoint) -> dict:
    """:func:`permutation_scores` of ``ckpt`` on the reference split's test sessions."""
    ws = test_windows(ctx, ckpt, ctx.scale.importance_stride)
    rng = seeds.stream(ctx.seed, "importance")
    return permutation_scores(ckpt, ws, rng, ctx.scale.importance_repeats, ctx.progress)


def reference_scores(ctx: Context) -> dict:
    """:func:`scores` of the run's Transformer, cached beside its checkpoint."""
    ckpt, _ = ctx.reference_transformer()
    path = ctx.work / "ckpt" / "transformer" / "importance.json"
    stamp = json.loads((ctx.work / "ckpt" / "transformer" / "reproduce.json").read_text())
    key = {"stamp": stamp, "scale": ctx.scale.to_dict()}
    if path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("key") == json.loads(json.dumps(key)):
            return cached["scores"]
    s = scores(ctx, ckpt)
    atomic_write_json(path, {"key": key, "scores": s})
    return s


def run(ctx: Context) -> Report:
    """Scores the 32 sensors of the run's Transformer; Table II layout and the heatmap."""
    s = reference_scores(ctx)
    score = np.asarray(s["score_pct"])
    ranking = [int(i) + 1 for i in np.argsort(-score, kind="stable")]
    paper = np.asarray(PAPER_TABLE_II)
    rho = _spearman(score, paper)
    sections = load_layout().section
    results = {
        **s,
        "sensors": list(range(1, 33)),
        "ranking": ranking,
        "ranked_scores_pct": [float(score[i - 1]) for i in ranking],
        "above_2_5_pct": int((score > 2.5).sum()),
        "paper_score_pct": list(PAPER_TABLE_II),
        "paper_ranking": [int(i) + 1 for i in np.argsort(-paper, kind="stable")],
        "paper_above_2_5_pct": int((paper > 2.5).sum()),
        "spearman_vs_paper": rho,
        "section_share_pct": section_shares_pct(score, sections),
        "paper_section_share_pct": section_shares_pct(paper, sections),
    }
    shares = results["section_share_pct"]
    paper_shares = results["paper_section_share_pct"]
    md = markdown(score, paper) + (
        f"\nBase mean error (unpermuted): elbow {s['base_error_mm']['elbow']:.0f} mm, wrist "
        f"{s['base_error_mm']['wrist']:.0f} mm over {s['windows']:,} test windows. Sensors "
        f"above 2.5 %: {results['above_2_5_pct']} on the twin, "
        f"{results['paper_above_2_5_pct']} in the paper. Ranking, most important first: "
        f"{', '.join(map(str, ranking))}. Spearman correlation with the paper's scores: "
        f"{rho:.2f}. Share of the positive importance by section, twin (paper): "
        + ", ".join(f"{k} {v:.1f} % ({paper_shares[k]:.1f} %)" for k, v in shares.items())
        + ".\n"
    )
    return Report(
        name=NAME,
        title="Table II: permutation importance of the 32 FSRs (twin beside the paper)",
        markdown=md,
        results=results,
        config={
            "model": "transformer (table-models)",
            "stride": ctx.scale.importance_stride,
            "repeats": ctx.scale.importance_repeats,
        },
        figures={f"{NAME}.png": figure(score, paper)},
    )


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    return float(np.corrcoef(ra, rb)[0, 1])


def markdown(score: np.ndarray, paper: np.ndarray) -> str:
    """Table II's layout (4 column pairs of 8 sensors), twin score / paper score."""
    lines = [
        "Score (%) per sensor, twin / paper:",
        "",
        "| sensor | score | sensor | score | sensor | score | sensor | score |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in range(8):
        cells = []
        for col in range(4):
            i = col * 8 + row
            cells += [str(i + 1), f"{score[i]:.2f} / {paper[i]:.2f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(score: np.ndarray, paper: np.ndarray):
    """Heatmaps of the twin's and the paper's scores on the sensor layout, and bars."""
    layout = load_layout()
    fig = plt.figure(figsize=(15, 10))
    grid = fig.add_gridspec(2, 2, height_ratios=(3, 1.3))
    _draw_views([fig.add_subplot(grid[0, 0])], layout, score, "twin importance (%)")
    _draw_views([fig.add_subplot(grid[0, 1])], layout, paper, "paper importance (%)")
    ax = fig.add_subplot(grid[1, :])
    x = np.arange(1, 33)
    ax.bar(x - 0.2, score, 0.4, label="twin")
    ax.bar(x + 0.2, paper, 0.4, color="0.7", label="paper (Table II)")
    ax.axhline(2.5, color="k", lw=0.8, ls="--")
    ax.set_xticks(x)
    ax.set_xlabel("sensor (1-18 harness, 19-28 strap, 29-32 band)")
    ax.set_ylabel("E_i (%)")
    ax.legend()
    fig.suptitle("Permutation importance, averaged over elbow and wrist (left: twin, right: paper)")
    return fig
