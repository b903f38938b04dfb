"""``twin train``, ``evaluate``, ``calibrate`` and ``twin bench latency|throughput|trial``."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import typer

from twin import checks
from twin.backends import BACKENDS
from twin.estimation.registry import MODELS
from twin.io import check_output_dir
from twin.seeds import check_seed

bench_app = typer.Typer(
    help="Benchmarks (estimation latency and throughput, the trial loop).", no_args_is_help=True
)


def train(
    model: str = typer.Option(..., help=f"One of {', '.join(MODELS)}."),
    data: Path = typer.Option(..., help="Dataset folder (manifest.json + sessions)."),
    out: Path = typer.Option(..., help="Checkpoint folder to write."),
    seed: int = typer.Option(0, help="Seed of init, dropout, batches, masks and split."),
    config: Path | None = typer.Option(None, help="JSON file of training hyper-parameters."),
    threads: int | None = typer.Option(None, help="torch threads (default: the config's)."),
    progress: bool = typer.Option(True, help="Show progress bars."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as one JSON line."),
) -> None:
    """Trains an estimator with early stopping on the validation sessions."""
    from twin.estimation.train import load_train_config, train_model

    check_seed(seed)
    check_output_dir(out, "--out")

    cfg = load_train_config(config, {"threads": threads} if threads else None)
    _, metrics = train_model(model, data, out, seed, cfg, progress)
    typer.echo(
        json.dumps({"checkpoint": str(out), "metrics": metrics}, indent=None if as_json else 2)
    )


def evaluate(
    checkpoint: str = typer.Option(..., help="Checkpoint folder or shipped name (default)."),
    data: Path = typer.Option(..., help="Dataset folder."),
    split: str = typer.Option("test", help="test, val, train (the checkpoint's) or all."),
    threads: int = typer.Option(1, help="Threads."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Per-joint Euclidean RMSE (mm), std, per-axis RMSE, 90th percentile, speed."""
    from twin.estimation.evaluate import evaluate_checkpoint

    result = evaluate_checkpoint(checkpoint, data, split, threads)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    for joint in ("elbow", "wrist"):
        typer.echo(
            f"{joint}: RMSE {result[f'{joint}_rmse_mm']:.1f} mm "
            f"(std {result[f'{joint}_std_mm']:.1f}, p90 {result[f'{joint}_p90_mm']:.1f})"
        )
    if "coverage_95" in result:
        for joint in ("elbow", "wrist"):
            r = result["region_radius_mm"][joint]
            typer.echo(
                f"{joint}: {result['coverage_95'][joint]:.1%} inside the 95 % region "
                f"(radius mean {r['mean']:.0f} mm, p95 {r['p95']:.0f} mm)"
            )
    typer.echo(f"{result['n_windows']} windows, {result['windows_per_s']:.0f} windows/s")


def calibrate(
    checkpoint: str = typer.Option(..., help="Checkpoint folder or shipped name (default)."),
    data: Path = typer.Option(
        ..., help="Dataset of new donnings (not the training ones, not the test ones)."
    ),
    split: str = typer.Option("all", help="Which of its sessions: all, or the checkpoint's."),
    level: float = typer.Option(0.95, help="Share of a donning's windows the regions hold."),
    donning_level: float = typer.Option(
        0.95, help="Share of donnings for which they do (95/95: a tolerance region)."
    ),
    threads: int = typer.Option(1, help="Threads."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Calibrate the estimate's uncertainty regions (split conformal) into the checkpoint."""
    import math

    from twin.errors import TwinError
    from twin.estimation.evaluate import calibrate_checkpoint

    for flag, value in (("--level", level), ("--donning-level", donning_level)):
        if not (math.isfinite(value) and 0.0 < value < 1.0):
            raise TwinError(f"{flag} must lie in (0, 1), got {value}")
    cal = calibrate_checkpoint(checkpoint, data, split, level, donning_level, threads)
    result: dict[str, Any] = {
        "level": cal.level,
        "donning_level": cal.donning_level,
        "radius_mm": {j: r * 1000.0 for j, r in cal.radius_m.items()},
        "record": cal.record,
    }
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    typer.echo(
        f"calibrated regions on {len(cal.record['sessions'])} donnings ({checkpoint}): elbow "
        f"{result['radius_mm']['elbow']:.0f} mm, wrist {result['radius_mm']['wrist']:.0f} mm "
        f"hold {cal.level:.0%} of the windows of {cal.donning_level:.0%} of donnings"
    )


def ensemble(
    member: list[str] = typer.Option(
        ..., help="A member checkpoint (folder or shipped name); give it 2 or more times."
    ),
    out: Path = typer.Option(..., help="New folder for the ensemble."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Make an ensemble checkpoint: the mean of its members' estimates.

    The members must share the window, the channels and the normaliser (trained on the
    same data and split). Calibrate the result with ``twin calibrate`` before trials.
    """
    from twin.estimation.checkpoint import make_ensemble

    ckpt = make_ensemble(out, list(member))
    if as_json:
        result = {
            "out": str(out),
            "members": ckpt.record["ensemble_members"],
            "sources": list(member),
            "window": ckpt.window,
            "uncertainty_m": ckpt.uncertainty_m,
        }
        typer.echo(json.dumps(result, indent=2))
        return
    typer.echo(f"wrote an ensemble of {len(member)} members to {out} ({ckpt.window}-sample window)")


@bench_app.command("latency")
def latency(
    checkpoint: str | None = typer.Option(
        None, help="Checkpoint (default: shipped default, else an untrained paper-config TST)."
    ),
    n: int = typer.Option(2000, help="Windows timed per path."),
    onnx: bool = typer.Option(True, help="Also time ONNX Runtime (1 thread)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Batch-1 latency on 1 thread: eager PyTorch vs the fast path, in the same run."""
    from twin.estimation.bench import latency as run_latency

    with tempfile.TemporaryDirectory() as tmp:
        result = run_latency(checkpoint, n, onnx_dir=Path(tmp) if onnx else None)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    for k, v in result.items():
        typer.echo(f"{k:22s} {v:.4g}" if isinstance(v, float) else f"{k:22s} {v}")


@bench_app.command("throughput")
def throughput(
    checkpoint: str | None = typer.Option(None, help="As for latency."),
    threads: int = typer.Option(2, help="Threads."),
    windows: int = typer.Option(4096, help="Random windows to evaluate."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """Offline windows per second: eager batched vs the fast path."""
    from twin.estimation.bench import throughput as run_throughput

    result = run_throughput(checkpoint, threads, windows)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    for k, v in result.items():
        typer.echo(f"{k:22s} {v:.4g}" if isinstance(v, float) else f"{k:22s} {v}")


@bench_app.command("trial")
def trial(
    scenario: str = typer.Option("blocking", help="Scenario of the timed trials."),
    index: int = typer.Option(0, help="Trial index (its seed derives from --seed)."),
    seed: int = typer.Option(0, help="Batch seed."),
    checkpoint: str = typer.Option("default", help="Estimator of the estimate-driven trial."),
    rerun: bool = typer.Option(True, "--rerun/--no-rerun", help="Time the recording too."),
    out: Path | None = typer.Option(
        None, help="Keep the timed recordings in this folder (default: a temporary one)."
    ),
    as_json: bool = typer.Option(False, "--json", help="Print JSON."),
) -> None:
    """One trial per policy kind (oracle, pause_resume): realtime factor and seconds per
    stage (physics, control, device, estimator, policy, ground truth, recording)."""
    from twin.hri.bench import bench_trial
    from twin.record.scene import scene_entities
    from twin.record.trial import record_trial

    def recorder(result, out_dir):
        return record_trial(result, out_dir)

    if rerun:
        scene_entities()  # built once per process (a batch worker's first recording)

    if out is not None:
        check_output_dir(out, "--out")
    result = bench_trial(
        scenario, index, seed, checkpoint, recorder=recorder if rerun else None, out=out
    )
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    for t in result["trials"]:
        stages = ", ".join(f"{k} {v:.2f}" for k, v in t["stage_s"].items())
        typer.echo(
            f"{t['policy']:13s} {t['simulated_s']:.1f} s simulated in {t['wall_s']:.2f} s "
            f"(x{t['realtime_factor']:.1f}; cpu x{t['realtime_factor_cpu']:.1f}): {stages}"
        )


def tune(
    model: str = typer.Option(..., help=f"The estimator to tune: one of {', '.join(MODELS)}."),
    data: Path = typer.Option(..., help="Dataset folder (manifest.json + sessions)."),
    trials: int = typer.Option(..., help="Configurations to try."),
    out: Path = typer.Option(..., help="Folder for best_config.json, trials.json and summary.md."),
    seed: int = typer.Option(
        0, help="Seed of the split, the trials' training and the sampling (train with it)."
    ),
    config: Path | None = typer.Option(
        None, help="Base training config (JSON); its keys are held fixed, not searched."
    ),
    backend: str = typer.Option(
        "local",
        help=f"One of {', '.join(BACKENDS)} (local: trials in turn, median stopping; "
        "ray: Ray Tune, ASHA).",
    ),
    address: str | None = typer.Option(
        None, help="Ray cluster address (--backend ray; default: a local Ray runtime)."
    ),
    workers: int = typer.Option(2, help="CPUs of a local Ray runtime."),
    progress: bool = typer.Option(True, help="Show progress."),
    as_json: bool = typer.Option(False, "--json", help="Print the result (trials.json) as JSON."),
) -> None:
    """Searches the estimator's hyper-parameters on the validation sessions (never test)."""
    from twin.estimation.tune import summary_table, tune_model

    check_seed(seed)
    checks.count(trials, "--trials")
    checks.count(workers, "--workers")
    check_output_dir(out, "--out")

    result = tune_model(model, data, trials, out, seed, config, backend, address, workers, progress)
    if as_json:
        typer.echo(json.dumps(result))
        return
    typer.echo(summary_table(result))
    typer.echo(f"best config: {out / 'best_config.json'} (twin train --config it --seed {seed})")
