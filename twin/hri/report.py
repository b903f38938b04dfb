"""The paper's Table IV from a batch folder: per scenario and policy, the outcome rates."""

from __future__ import annotations

from collections import defaultdict

from twin.hri.scoring import OUTCOMES, PAPER_NAMES

#: Table IV of the paper (FMG-driven pause/resume, 60 trials per session).
PAPER_TABLE_IV = {
    "blocking": {"success": 0.84, "missed_stop": 0.05, "unnecessary_stop": 0.11},
    "natural": {"success": 0.90, "missed_stop": 0.10, "unnecessary_stop": 0.00},
}


def table(trials: list[dict]) -> list[dict]:
    """One row per (scenario, policy): counts and rates of each outcome."""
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
        rows.append(row)
    return rows


def markdown(rows: list[dict]) -> str:
    """Table IV layout: success / missed stop (false positive) / unnecessary stop (false
    negative), with the paper's figures beside the estimator-driven policy."""
    lines = [
        "| scenario | policy | trials | stop needed | success | missed stop (FP) "
        "| unnecessary stop (FN) | contacts | paper success / FP / FN |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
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
            f"{r['unnecessary_stop_rate']:.0%} | {r['contacts']} | {ref} |"
        )
    return "\n".join(lines) + "\n"
