"""Scenario batches: many trials, parallel processes, deterministic and resumable.

A batch folder holds ``batch.json`` (what was asked, seeds, versions) and one
``trials/<trial_id>.json`` per finished trial (written atomically, so an interrupted batch
leaves only whole files). Re-running the same command skips the trials that are there.
The trials run on a backend (twin.backends): local processes or Ray; a worker returns the
summary and the driver writes it, so a Ray cluster needs no shared folder for them.
A trial's seed depends on the batch seed, the scenario and the trial index, not on the
policy, so every policy meets the same human motions.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

from policies import make_policy, policy_label
from twin import checks, seeds
from twin.backends import check_backend, map_units
from twin.errors import InputFormatError, TwinError
from twin.hri.scenarios import SCENARIOS, mocap_takes
from twin.hri.sensing import estimate_stream_for
from twin.hri.trial import TrialConfig, TrialResult, TrialRunner
from twin.io import atomic_write_json


def trial_seed(batch_seed: int, scenario: str, index: int) -> int:
    """The seed of trial ``index`` of ``scenario`` in a batch seeded ``batch_seed``."""
    return seeds.derive(batch_seed, "trial", seeds.name_key(scenario), index)


@dataclass(frozen=True)
class BatchSpec:
    """A batch request (what ``twin trials run`` was asked)."""

    scenario: str
    trials: int
    policy: str
    seed: int
    checkpoint: str = "default"
    rerun: bool = False
    mocap_dir: str | None = None

    def __post_init__(self) -> None:
        # Caught here, not in a worker after the pool has started. The scenario and the
        # policy become file names (batch-<scenario>-<policy>.json, trial ids): only the
        # registered names pass, and a learned actor's folder name is made file-safe
        # (policy_label), so nothing is written outside --out. A learned actor is loaded
        # once here, so a bad folder fails before the pool starts.
        if self.scenario not in SCENARIOS:
            raise TwinError(f"unknown scenario {self.scenario!r}; choose one of {SCENARIOS}")
        try:
            make_policy(self.policy)
        except ValueError as exc:
            raise TwinError(str(exc)) from None
        checks.count(self.trials, "--trials", minimum=1)
        seeds.check_seed(self.seed)
        if self.mocap_dir is not None:
            if self.scenario != "mocap":
                raise TwinError(f"--mocap DIR is for --scenario mocap, not {self.scenario!r}")
            try:
                mocap_takes(self.mocap_dir)
            except InputFormatError as exc:
                raise TwinError(f"--mocap: {exc}") from None

    def takes(self) -> list[str] | None:
        """The recordings trials 0, 1, ... play (``--mocap DIR``), None without one."""
        if self.mocap_dir is None:
            return None
        takes = mocap_takes(self.mocap_dir)
        return [str(takes[i % len(takes)]) for i in range(self.trials)]

    def configs(self) -> list[TrialConfig]:
        return [
            TrialConfig(
                self.scenario,
                i,
                trial_seed(self.seed, self.scenario, i),
                self.policy,
                self.mocap_dir,
            )
            for i in range(self.trials)
        ]


def trial_path(out_dir: Path, config: TrialConfig) -> Path:
    return Path(out_dir) / "trials" / f"{config.trial_id}.json"


def finished(out_dir: Path, config: TrialConfig) -> bool:
    """A trial counts as done when its JSON is there and whole."""
    path = trial_path(out_dir, config)
    if not path.is_file():
        return False
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError):
        return False
    return isinstance(data, dict) and data.get("seed") == config.seed and "outcome" in data


#: Writes a trial's recording under the batch folder and returns its path relative to it
#: (None when it failed; the summary then says why): the hook through which the record
#: layer (``twin.record.trial.record_trial``) is passed in from above. It runs in the
#: worker, so it must be a module-level function.
TrialRecorder = Callable[[TrialResult, Path, "BatchSpec | None", dict | None], str | None]


# --- worker side ---------------------------------------------------------------------------

_RUNNER: TrialRunner | None = None


def _worker_init() -> None:
    global _RUNNER
    _RUNNER = TrialRunner()


def _run_one(
    config: TrialConfig, out_dir: str, spec: BatchSpec, recorder: TrialRecorder | None
) -> dict:
    assert _RUNNER is not None
    motion, description = _RUNNER.motion_for(config)
    policy = make_policy(config.policy)
    stream = (
        estimate_stream_for(motion, config.seed, spec.checkpoint) if policy.uses_estimate else None
    )
    result: TrialResult = _RUNNER.run(config, motion, stream, policy, description)
    summary = result.summary()
    if spec.rerun and recorder is not None:
        # Recordings are written where the worker runs: on a cluster, a shared --out.
        summary["recording"] = recorder(result, Path(out_dir), spec, summary)
    return summary


# --- driver side ---------------------------------------------------------------------------


def _batch_meta(spec: BatchSpec) -> dict:
    return {
        "scenario": spec.scenario,
        "trials": spec.trials,
        "policy": spec.policy,
        "seed": spec.seed,
        "checkpoint": spec.checkpoint,
        "rerun": spec.rerun,
        "mocap_dir": spec.mocap_dir,
        # The recordings the trials play, in trial order (--mocap DIR).
        "takes": spec.takes(),
        "versions": {d: version(d) for d in ("fmg-twin", "mujoco", "myo-sim", "numpy")},
    }


#: Trials a recording worker runs before it is replaced by a fresh one: rerun-sdk keeps
#: about 6 MB per recording stream for the life of the process (BENCHMARKS.md `## Soak`),
#: so a worker that wrote 1000 recordings would have grown by ~6 GB.
RECORDING_WORKER_TASKS = 16

#: What a resumed batch must share with the one that wrote the folder. ``trials`` may
#: grow (a trial's seed depends on its index, not on the count, so the trials already there
#: are the ones the larger batch would run), never shrink.
RESUME_KEYS = ("scenario", "policy", "seed", "checkpoint", "rerun", "mocap_dir")


def _check_resume(meta_path: Path, meta: dict) -> None:
    """A folder is resumed only by the same request (or the same with more trials).

    Raises:
        TwinError: the file is not a batch's JSON, or another request wrote it.
    """
    try:
        old = json.loads(meta_path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise TwinError(
            f"{meta_path}: not a batch file ({exc}); use another --out folder"
        ) from None
    if not isinstance(old, dict):
        raise TwinError(f"{meta_path}: not a batch file (a JSON object expected)")
    diff = [k for k in RESUME_KEYS if old.get(k) != meta[k]]
    if not isinstance(old.get("trials"), int) or old["trials"] > meta["trials"]:
        diff.append("trials")
    if diff:
        was = ", ".join(f"{k} {old.get(k)!r} (now {meta[k]!r})" for k in diff)
        raise TwinError(
            f"{meta_path} was written for {was}: resume with the same settings (--trials "
            "may only grow) or use another --out folder"
        )


def run_batch(
    spec: BatchSpec,
    out_dir: Path,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "local",
    address: str | None = None,
    recorder: TrialRecorder | None = None,
) -> list[dict]:
    """Run (or finish) a batch into ``out_dir``; returns the summaries of all its trials.

    Args:
        spec: the batch.
        out_dir: batch folder (created; a finished trial in it is not run again).
        workers: worker processes (local backend, or the CPUs of a local Ray runtime).
        progress: called with (done, total) as trials finish.
        backend: ``local`` or ``ray`` (see twin.backends).
        address: Ray cluster address (None: a local Ray runtime).
        recorder: writes each trial's recording when ``spec.rerun`` is set.

    Raises:
        TwinError: ``out_dir`` holds this scenario and policy for another seed, or
            recordings were asked for without a recorder.
    """
    return run_batches([spec], out_dir, workers, progress, backend, address, recorder)


def run_batches(
    specs: list[BatchSpec],
    out_dir: Path,
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    backend: str = "local",
    address: str | None = None,
    recorder: TrialRecorder | None = None,
) -> list[dict]:
    """Several batches in one pool of workers (each worker builds its scene once)."""
    check_backend(backend)
    if recorder is None and any(s.rerun for s in specs):
        raise TwinError("recordings were asked for (rerun) but no recorder was given")
    out_dir = Path(out_dir)
    (out_dir / "trials").mkdir(parents=True, exist_ok=True)
    jobs: list[tuple[TrialConfig, BatchSpec]] = []
    for spec in specs:
        meta_path = out_dir / f"batch-{spec.scenario}-{policy_label(spec.policy)}.json"
        meta = _batch_meta(spec)
        if meta_path.exists():
            _check_resume(meta_path, meta)
        atomic_write_json(meta_path, meta)
        jobs += [(c, spec) for c in spec.configs()]
    todo = estimator_driven_first([(c, s) for c, s in jobs if not finished(out_dir, c)])
    if todo:
        _check_inputs({s for _, s in todo}, backend)
    total, done = len(jobs), len(jobs) - len(todo)
    if progress:
        progress(done, total)

    def on_result(i: int, summary: dict) -> None:
        nonlocal done
        atomic_write_json(trial_path(out_dir, todo[i][0]), summary)
        done += 1
        if progress:
            progress(done, total)

    # Absolute: a Ray worker does not share the driver's working folder.
    units = [(c, str(out_dir.resolve()), s, recorder) for c, s in todo]
    recycle = RECORDING_WORKER_TASKS if any(s.rerun for _, s in todo) else None
    map_units(
        _run_one,
        units,
        backend,
        address,
        workers,
        on_result,
        initializer=_worker_init,
        spawn=True,
        max_tasks_per_child=recycle,
    )
    return [json.loads(trial_path(out_dir, c).read_text()) for c, _ in jobs]


def estimator_driven_first(
    jobs: list[tuple[TrialConfig, BatchSpec]],
) -> list[tuple[TrialConfig, BatchSpec]]:
    """``jobs`` with the estimator-driven trials first, each group in its own order: they
    take about three times as long as the others, and started first they leave the short
    ones to fill the workers' last minutes."""
    estimated = {s.policy: make_policy(s.policy).uses_estimate for _, s in jobs}
    return sorted(jobs, key=lambda job: not estimated[job[1].policy])


def _check_inputs(specs: set[BatchSpec], backend: str) -> None:
    """What every worker would fail on, checked once in the driver before the pool starts
    (else each worker prints its own traceback above the one clear message)."""
    from twin.estimation.checkpoint import load_checkpoint
    from twin.scene.robot import panda_path

    if backend == "local":  # a cluster resolves the models on its own machines
        panda_path()
    for checkpoint in sorted({s.checkpoint for s in specs if make_policy(s.policy).uses_estimate}):
        load_checkpoint(checkpoint)


def load_trials(out_dir: Path) -> list[dict]:
    """Every trial summary in a batch folder (all scenarios and policies)."""
    paths = sorted((Path(out_dir) / "trials").glob("*.json"))
    if not paths:
        raise TwinError(
            f"no trials in {out_dir}/trials: run `twin trials run --out {out_dir}` first"
        )
    out = []
    for p in paths:
        try:
            data = json.loads(p.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise TwinError(f"{p}: not valid JSON ({exc})") from None
        if not isinstance(data, dict) or "outcome" not in data:
            raise TwinError(f"{p}: not a trial summary (a JSON object with 'outcome')")
        out.append(data)
    return out


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)))
