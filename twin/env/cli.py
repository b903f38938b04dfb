"""``twin learn --algo ppo --steps N --seed S --out DIR``."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from twin import checks, seeds
from twin.errors import TwinError

ALGOS = ("ppo", "dagger")


def learn(
    out: Path = typer.Option(..., help="Folder for the actor, training log and curve."),
    steps: int = typer.Option(20_000, help="Environment steps (agent actions) in all."),
    seed: int = typer.Option(0, help="Seed of the network, the sampling and the people."),
    algo: str = typer.Option(
        "ppo",
        help=f"Algorithm: {', '.join(ALGOS)} (dagger: imitate the oracle from the estimate).",
    ),
    envs: int = typer.Option(2, help="Environment processes."),
    checkpoint: str = typer.Option("default", help="The estimator the environments run."),
    ticks_per_step: int = typer.Option(5, help="Control ticks (10 ms) per agent step."),
    progress: bool = typer.Option(True, help="Show a progress bar."),
    max_wall_s: float | None = typer.Option(
        None, "--seconds", help="Stop after this many wall seconds (the actor so far is kept)."
    ),
    pause_weight: float = typer.Option(
        8.0, help="dagger: loss weight of the oracle's pauses relative to its goes."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
) -> None:
    """Train a path-speed policy on the HRI environment (then --policy learned:DIR)."""
    if algo not in ALGOS:
        raise TwinError(f"--algo {algo!r}: choose one of {ALGOS}")
    seeds.check_seed(seed)
    checks.count(steps, "--steps", minimum=1)
    checks.count(envs, "--envs", minimum=1)
    checks.count(ticks_per_step, "--ticks-per-step", minimum=1)
    if max_wall_s is not None:
        checks.positive(max_wall_s, "--seconds")
    checks.positive(pause_weight, "--pause-weight")
    if algo == "dagger":
        from twin.env.dagger import DaggerConfig, learn_dagger

        summary = learn_dagger(
            out,
            steps,
            seed,
            envs,
            checkpoint,
            ticks_per_step,
            progress,
            max_wall_s,
            DaggerConfig(pause_weight=pause_weight),
        )
    else:
        from twin.env.learn import learn as run_learn

        summary = run_learn(
            out, steps, seed, envs, checkpoint, ticks_per_step, progress, max_wall_s
        )
    if as_json:
        typer.echo(json.dumps({"out": str(out), **summary}))
    else:
        typer.echo(f"wrote {out} ({summary['steps']} steps, {summary['wall_s']} s)")
