"""The paper's Table IV from a batch folder: per scenario and policy, the outcome rates."""

from __future__ import annotations

import math
from collections import defaultdict

from twin.hri.scoring import OUTCOMES, PAPER_NAMES

#: A missed stop of fewer ticks than this (0.1 s at the 10 ms control tick) is a late stop:
#: ``missed_stops_short`` counts them per row.
SHORT_MISS_TICKS = 10
#: Per-trial estimate errors a row pools (quadratic mean over the trials that have one).
ESTIMATE_KEYS = (
    "elbow_estimate_rmse_mm",
    "wrist_estimate_rmse_mm",
    "elbow_estimate_rmse_near_mm",
    "wrist_estimate_rmse_near_mm",
)

#: Table IV of the paper (FMG-driven pause/resume, 60 trials per session).
PAPER_TABLE_IV = {
    "blocking": {"success": 0.84, "missed_stop": 0.05, "unnecessary_stop": 0.11},
    "natural": {"success": 0.90, "missed_stop": 0.10, "unnecessary_stop": 0.00},
}


def _quadratic_mean(values: list[float]) -> float | None:
    return round(math.sqrt(sum(v * v for v in values) / len(values)), 1) if values else None


def table(trials: list[dict]) -> list[dict]:
    """One row per (scenario, policy): counts and rates of each outcome, how many missed
    stops were short (``missed_stops_short``) or touched the arm
    (``missed_stops_with_contact``), and the estimator's error (:data:`ESTIMATE_KEYS`: the
    quadratic mean of the trials' RMSEs, each trial weighing the same; None for a policy
    without an estimate or summaries written before the trials recorded it)."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for t in trials:
        groups[(t["scenario"], t["policy"])].append(t)
    rows = []
    for (scenario, policy), ts in sorted(groups.items()):
        n = len(ts)
        row = {
            "scenario": scenario,
            "policy": policy,
            "trials": n,
            "stop_needed": sum(bool(t["stop_needed"]) for t in ts),
            "contacts": sum(int(t["contacts"]) for t in ts),
            "trials_with_contact": sum(int(t["contacts"]) > 0 for t in ts),
        }
        for o in OUTCOMES:
            k = sum(t["outcome"] == o for t in ts)
            row[o] = k
            row[f"{o}_rate"] = round(k / n, 4) if n else 0.0
            row[PAPER_NAMES[o] + "_rate"] = row[f"{o}_rate"]
        completed = [t["completion_time_s"] for t in ts if t.get("completion_time_s") is not None]
        row["mean_completion_time_s"] = (
            round(sum(completed) / len(completed), 2) if completed else None
        )
        row["mean_time_paused_s"] = round(sum(t["time_paused_s"] for t in ts) / n, 2) if n else 0.0
        row["min_true_distance_mm"] = min(t["min_true_distance_mm"] for t in ts)
        missed = [t for t in ts if t["outcome"] == "missed_stop"]
        row["missed_stops_short"] = sum(int(t["missed_ticks"]) < SHORT_MISS_TICKS for t in missed)
        row["missed_stops_with_contact"] = sum(int(t["contacts"]) > 0 for t in missed)
        for key in ESTIMATE_KEYS:
            row[key] = _quadratic_mean([t[key] for t in ts if t.get(key) is not None])
        rows.append(row)
    return rows


def _pair(row: dict, suffix: str) -> str:
    elbow, wrist = (
        row.get(f"elbow_estimate_rmse{suffix}_mm"),
        row.get(f"wrist_estimate_rmse{suffix}_mm"),
    )
    return "" if elbow is None or wrist is None else f"{elbow:.0f} / {wrist:.0f}"


def markdown(rows: list[dict]) -> str:
    """Table IV layout: success / missed stop (false positive) / unnecessary stop (false
    negative), with the paper's figures beside the estimator-driven policy, and the
    estimator's elbow / wrist RMSE in the trials (all live ticks; ticks near the robot)."""
    lines = [
        "| scenario | policy | trials | stop needed | success | missed stop (FP) "
        "| unnecessary stop (FN) | contacts | estimate RMSE elbow / wrist (mm) "
        "| same, near the robot | paper success / FP / FN |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        paper = PAPER_TABLE_IV.get(r["scenario"])
        ref = (
            f"{paper['success']:.0%} / {paper['missed_stop']:.0%} / {paper['unnecessary_stop']:.0%}"
            if paper and r["policy"] == "pause_resume"
            else ""
        )
        lines.append(
            f"| {r['scenario']} | {r['policy']} | {r['trials']} | {r['stop_needed']} | "
            f"{r['success_rate']:.0%} | {r['missed_stop_rate']:.0%} | "
            f"{r['unnecessary_stop_rate']:.0%} | {r['contacts']} | "
            f"{_pair(r, '')} | {_pair(r, '_near')} | {ref} |"
        )
    return "\n".join(lines) + "\n"
