"""The safety/availability trade-off of each policy: success against missed-stop rate as
its margin (or its region's coverage) varies (``twin trials frontier``).

Each point is one policy spec (``pause_resume:clearance_m=0.25``, ``calibrated:
region_scale=0.5``, ...) run on both synthetic scenarios with the same trial seeds; its
rates pool the two scenarios. Points from other batch folders (``--from DIR``, e.g. the
Table IV batches at 2 x 60) join the figure as they are.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from twin.hri.report import PAPER_TABLE_IV
from twin.io import atomic_path

#: The specs swept by default: the paper's rule over its clearance, the calibrated rule
#: over the scale of its 95/95 region, the oracle over its clearance (the nominal spec of
#: each is in the list, so every curve passes through the policy as shipped).
FRONTIER_SPECS: tuple[str, ...] = (
    "pause_resume:clearance_m=0.10",
    "pause_resume",
    "pause_resume:clearance_m=0.25",
    "pause_resume:clearance_m=0.35",
    "calibrated:region_scale=0.50",
    "calibrated:region_scale=0.75",
    "calibrated",
    "oracle:clearance_m=0.05",
    "oracle",
)
#: Scenarios every point runs.
FRONTIER_SCENARIOS = ("blocking", "natural")


def frontier_points(trials: list[dict]) -> list[dict]:
    """One point per policy spec over the trials of the synthetic scenarios: trials,
    success and missed-stop rates (pooled), and the per-scenario counts."""
    groups: dict[str, list[dict]] = defaultdict(list)
    for t in trials:
        if t["scenario"] in FRONTIER_SCENARIOS:
            groups[t["policy"]].append(t)
    points = []
    for spec, ts in sorted(groups.items()):
        n = len(ts)
        base, _, params = spec.partition(":")
        points.append(
            {
                "policy": spec,
                "base": base if not spec.startswith("learned:") else "learned",
                "parameters": params,
                "trials": n,
                "scenarios": sorted({t["scenario"] for t in ts}),
                "success_rate": round(sum(t["outcome"] == "success" for t in ts) / n, 4),
                "missed_stop_rate": round(sum(t["outcome"] == "missed_stop" for t in ts) / n, 4),
                "unnecessary_stop_rate": round(
                    sum(t["outcome"] == "unnecessary_stop" for t in ts) / n, 4
                ),
            }
        )
    return points


def plot_frontier(path: Path, points: list[dict], title: str = "") -> None:
    """Success against missed-stop rate, one line per policy, points labelled by their
    parameters (PNG, written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    by_base: dict[str, list[dict]] = defaultdict(list)
    for p in points:
        by_base[p["base"]].append(p)
    for base, ps in sorted(by_base.items()):
        ps = sorted(ps, key=lambda p: p["missed_stop_rate"])
        x = np.array([p["missed_stop_rate"] for p in ps]) * 100
        y = np.array([p["success_rate"] for p in ps]) * 100
        ax.plot(x, y, "o-", label=base)
        for p, xi, yi in zip(ps, x, y, strict=True):
            label = p["parameters"] or "as shipped"
            ax.annotate(
                f"{label} (n={p['trials']})",
                (xi, yi),
                fontsize=7,
                xytext=(4, 3),
                textcoords="offset points",
            )
    paper = list(PAPER_TABLE_IV.values())
    ax.scatter(
        [100 * float(np.mean([p["missed_stop"] for p in paper]))],
        [100 * float(np.mean([p["success"] for p in paper]))],
        marker="*",
        s=120,
        color="k",
        label="paper (Table IV, mean)",
    )
    ax.set_xlabel("missed stops (% of trials)")
    ax.set_ylabel("success (% of trials)")
    ax.set_xlim(-2, 102)
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or "Safety against availability (blocking + natural)")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
