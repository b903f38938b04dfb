"""``twin trials run``, ``twin trials report`` and ``twin trials review`` (twin.record)."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from tqdm import tqdm

from policies import POLICIES
from twin import checks
from twin.backends import BACKENDS
from twin.hri.batch import BatchSpec, default_workers, load_trials, run_batch
from twin.hri.report import markdown, table
from twin.hri.scenarios import SCENARIOS
from twin.io import atomic_write_bytes, atomic_write_json, check_output_dir
from twin.record.cli import review
from twin.seeds import check_seed

app = typer.Typer(
    help="HRI trials: scenario batches, scoring and the paper's Table IV.", no_args_is_help=True
)
app.command("review")(review)


@app.command("run")
def run(
    scenario: str = typer.Option(
        ...,
        help=f"One of {', '.join(SCENARIOS)} (blocking: session 1, natural: session 2, "
        "mocap: real recordings).",
    ),
    trials: int = typer.Option(60, help="Number of trials."),
    policy: str = typer.Option(
        "pause_resume",
        help=f"One of {', '.join(sorted(POLICIES))}, or learned:DIR (a `twin learn` actor).",
    ),
    workers: int = typer.Option(default_workers(), help="Worker processes."),
    out: Path = typer.Option(
        ..., "--out", help="Batch folder (resumable: finished trials are kept)."
    ),
    seed: int = typer.Option(
        0, help="Batch seed: trial seeds derive from it, the scenario and the index."
    ),
    checkpoint: str = typer.Option(
        "default", help="Estimator checkpoint (folder or shipped name)."
    ),
    rerun: bool = typer.Option(
        False, "--rerun/--no-rerun", help="Write a Rerun recording per trial (under --out)."
    ),
    backend: str = typer.Option(
        "local", help=f"One of {', '.join(BACKENDS)} (local: a process pool)."
    ),
    address: str | None = typer.Option(
        None, help="Ray cluster address (--backend ray; default: a local Ray runtime)."
    ),
    mocap: Path | None = typer.Option(
        None,
        "--mocap",
        help="--scenario mocap: a folder of recordings (Vicon CSV, generic CSV, C3D, BVH, at "
        "any depth) whose takes trials 0, 1, ... play in turn (default: the shipped sets, a "
        "take drawn per trial).",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON."),
) -> None:
    """Run a headless batch of trials (parallel, deterministic, resumable)."""
    mocap_dir = None if mocap is None else str(mocap.resolve())
    spec = BatchSpec(scenario, trials, policy, seed, checkpoint, rerun, mocap_dir)
    checks.count(workers, "--workers")
    check_output_dir(out, "--out")
    bars: list[tqdm] = []  # made at the first progress call: a refused batch shows no bar

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(tqdm(total=total, desc=f"{scenario}/{policy}", unit="trial"))
        bars[0].n = done
        bars[0].refresh()

    from twin.record.trial import record_trial

    summaries = run_batch(spec, out, workers, progress, backend, address, record_trial)
    for bar in bars:
        bar.close()
    rows = [r for r in table(summaries)]
    if as_json:
        typer.echo(json.dumps({"out": str(out), "trials": len(summaries), "rows": rows}))
        return
    typer.echo(markdown(rows))


@app.command("report")
def report(
    batch_dir: Path = typer.Argument(..., help="A folder written by `twin trials run`."),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON."),
) -> None:
    """Table IV per scenario and policy (JSON and Markdown also written into the folder)."""
    rows = table(load_trials(batch_dir))
    atomic_write_json(batch_dir / "report.json", {"rows": rows})
    atomic_write_bytes(batch_dir / "report.md", markdown(rows).encode())
    if as_json:
        typer.echo(json.dumps({"rows": rows}))
    else:
        typer.echo(markdown(rows))


@app.command("frontier")
def frontier(
    out: Path = typer.Option(..., "--out", help="Batch folder for the sweep (resumable)."),
    trials: int = typer.Option(10, help="Trials per scenario and point."),
    seed: int = typer.Option(0, help="Batch seed (the same people for every point)."),
    workers: int = typer.Option(default_workers(), help="Worker processes."),
    point: list[str] = typer.Option(
        [], "--point", help="A policy spec to run (repeatable; default: the built-in sweep)."
    ),
    from_dir: list[Path] = typer.Option(
        [], "--from", help="Also plot the points of these batch folders (e.g. Table IV's)."
    ),
    checkpoint: str = typer.Option("default", help="Estimator checkpoint."),
    as_json: bool = typer.Option(False, "--json", help="Print the points as JSON."),
) -> None:
    """Success against missed-stop rate as each policy's margin varies (frontier.png)."""
    from twin.hri.batch import run_batches
    from twin.hri.frontier import FRONTIER_SCENARIOS, FRONTIER_SPECS, frontier_points, plot_frontier

    check_seed(seed)
    checks.count(trials, "--trials")
    checks.count(workers, "--workers")
    check_output_dir(out, "--out")
    specs = [
        BatchSpec(scenario, trials, p, seed, checkpoint)
        for p in (point or list(FRONTIER_SPECS))
        for scenario in FRONTIER_SCENARIOS
    ]
    bar = tqdm(total=len(specs) * trials, desc="frontier", unit="trial")

    def progress(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    summaries = run_batches(specs, out, workers, progress)
    bar.close()
    for folder in from_dir:
        summaries += load_trials(folder)
    points = frontier_points(summaries)
    atomic_write_json(out / "frontier.json", {"seed": seed, "trials": trials, "points": points})
    plot_frontier(out / "frontier.png", points)
    if as_json:
        typer.echo(json.dumps({"out": str(out), "points": points}))
        return
    for p in points:
        typer.echo(
            f"{p['policy']:<40} n={p['trials']:<4} success {p['success_rate']:.0%}  "
            f"missed {p['missed_stop_rate']:.0%}"
        )
    typer.echo(f"wrote {out / 'frontier.png'}")


def demo(
    out: Path = typer.Option(Path("runs/demo"), "--out", help="Output folder (resumable)."),
    trials: int = typer.Option(4, help="Trials per scenario and policy."),
    workers: int = typer.Option(default_workers(), help="Worker processes."),
    seed: int = typer.Option(0, help="Batch seed."),
    rerun: bool = typer.Option(
        True, "--rerun/--no-rerun", help="Write a Rerun recording per trial (under --out)."
    ),
    checkpoint: str = typer.Option(
        "default", help="Estimator checkpoint (folder or shipped name)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
) -> None:
    """The main job: both scenarios with the shipped estimator and the oracle, headless."""
    from twin.hri.demo import DEMO_POLICIES, DEMO_SCENARIOS, run_demo

    check_seed(seed)
    checks.count(trials, "--trials")
    checks.count(workers, "--workers")
    check_output_dir(out, "--out")

    n = trials * len(DEMO_POLICIES) * len(DEMO_SCENARIOS)
    bar = tqdm(total=n, desc="demo trials", unit="trial")

    def progress(done: int, total: int) -> None:
        bar.n = done
        bar.refresh()

    from twin.record.trial import record_trial

    result = run_demo(out, trials, workers, seed, rerun, checkpoint, progress, record_trial)
    bar.close()
    if as_json:
        typer.echo(json.dumps(result))
        return
    typer.echo(markdown(result["rows"]))
    typer.echo(f"{n} trials in {result['wall_time_s']:.0f} s. Outputs in {out}/:")
    typer.echo("  trials/*.json   one summary per trial;  report.md, report.json   this table")
    if rerun:
        typer.echo(f"  recordings/*.rrd   open one with: twin view {out}/recordings/<trial>.rrd")
        typer.echo(f"  review: twin trials review {out}")
