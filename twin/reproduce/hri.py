"""``hri``: the paper's Table IV from scored trials of both scenarios.

Runs ``hri_trials`` trials per scenario (blocking, natural) and policy with
:func:`twin.hri.batch.run_batches` (resumable: the trials are kept under the run's work
folder) and tabulates them with :mod:`twin.hri.report`. The estimator is the scale's
``hri_checkpoint``: the shipped ``default`` at the tiny and small scales (this run's own
small-scale Transformer would be weaker), this run's Transformer at the paper scale.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from twin.hri.batch import BatchSpec, default_workers, run_batches
from twin.hri.report import PAPER_TABLE_IV, markdown, table
from twin.reproduce.context import Context, Report

NAME = "hri"
SCENARIOS = ("blocking", "natural")


def run(ctx: Context) -> Report:
    """The trials of every scenario and policy of the scale; Table IV."""
    s = ctx.scale
    checkpoint = s.hri_checkpoint
    if checkpoint == "run":
        ctx.reference_transformer()
        checkpoint = str(ctx.work / "ckpt" / "transformer")
    specs = [
        BatchSpec(scenario, s.hri_trials, policy, ctx.seed, checkpoint=checkpoint)
        for scenario in SCENARIOS
        for policy in s.hri_policies
    ]
    bar = tqdm(total=len(specs) * s.hri_trials, desc=NAME, unit="trial", disable=not ctx.progress)

    def progress(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    trials = run_batches(specs, ctx.work / "hri", workers=default_workers(), progress=progress)
    bar.close()
    rows = table(trials)
    return Report(
        name=NAME,
        title="Table IV: HRI trials (twin beside the paper)",
        markdown=markdown(rows)
        + "\nThe paper's figures (60 trials per session, FMG-driven pause/resume) stand "
        "beside the `pause_resume` rows; `oracle` applies the same rule to the true pose.\n",
        results={"rows": rows, "paper": PAPER_TABLE_IV},
        config={
            "scenarios": list(SCENARIOS),
            "policies": list(s.hri_policies),
            "trials_per_scenario": s.hri_trials,
            "checkpoint": checkpoint,
        },
        figures={f"{NAME}.png": figure(rows)},
    )


def figure(rows: list[dict]):
    """Stacked outcome rates per scenario and policy, and the paper's pause/resume."""
    outcomes = (("success", "tab:green"), ("missed_stop", "tab:red"),
                ("unnecessary_stop", "tab:orange"))  # fmt: skip
    labels = [f"{r['scenario']}\n{r['policy']}" for r in rows]
    rates = {o: [r[f"{o}_rate"] for r in rows] for o, _ in outcomes}
    for scenario, paper in PAPER_TABLE_IV.items():
        labels.append(f"{scenario}\npaper")
        for o, _ in outcomes:
            rates[o].append(paper[o])
    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(labels)), 4.5))
    x = np.arange(len(labels))
    bottom = np.zeros(len(labels))
    for o, colour in outcomes:
        ax.bar(x, rates[o], bottom=bottom, color=colour, label=o.replace("_", " "))
        bottom += np.asarray(rates[o])
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("fraction of trials")
    ax.set_title("Trial outcomes (missed stop = paper's false positive)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
