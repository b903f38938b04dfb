"""Where a trial's time goes: one trial per policy kind, timed stage by stage in one run
(``twin bench trial``).

Stages (wall seconds, :data:`twin.hri.trial.STAGES`): ``physics`` (the human's pose
written, five ``mj_step``, kinematics), ``control`` (the decision applied, the task's
path advanced, the servo command), ``device`` (the worn device's frames computed for the
trial, and read tick by tick from its FsrSource), ``estimator`` (the streaming
estimator), ``policy`` (observation and decision, fail-safe included), ``ground_truth``
(mesh clearance and contacts per tick; capsule clearances and the score after the loop),
``recording`` (the Rerun file). ``other`` is the rest of the wall time (the scenario's
motion, the log's arrays).

``realtime_factor`` is simulated seconds (pre-roll included) over wall seconds;
``realtime_factor_cpu`` the same over this process's CPU seconds, which a machine loaded
by other jobs inflates less than the wall time.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from policies import make_policy
from twin.hri.batch import trial_seed
from twin.hri.sensing import (
    SourceEstimateStream,
    _estimator,
    estimate_stream_for,
    trial_frames,
)
from twin.hri.trial import STAGES, TrialConfig, TrialResult, TrialRunner

#: The two policy kinds: the oracle (true pose, no sensing) and the estimator-driven rule.
BENCH_POLICIES = ("oracle", "pause_resume")

#: Writes a trial's recording into a folder (``twin.record.trial.record_trial``), passed
#: in from the CLI: the record layer sits above this one.
Recorder = Callable[[TrialResult, Path], Any]


#: Ticks of each policy kind's trial stepped before the timing (pre-roll and a second).
WARM_UP_TICKS = 250


def _warm_up(runner: TrialRunner, checkpoint: str, config: TrialConfig) -> None:
    """Loads the device model and the estimator and steps each policy kind's trial for
    :data:`WARM_UP_TICKS` ticks, so that every compiled kernel of the loop is loaded (or,
    on a fresh checkout, compiled: seconds) and the timed trials measure the loop, not
    one-off start-up."""
    motion, _ = runner.motion_for(config)
    for name in BENCH_POLICIES:
        policy = make_policy(name)
        stream = (
            estimate_stream_for(motion, config.seed, checkpoint) if policy.uses_estimate else None
        )
        episode = runner.start(config, motion, stream, policy)
        try:
            for _ in range(WARM_UP_TICKS):
                episode.step()
        finally:
            episode.close()


def bench_trial(
    scenario: str = "blocking",
    index: int = 0,
    seed: int = 0,
    checkpoint: str = "default",
    policies: tuple[str, ...] = BENCH_POLICIES,
    recorder: Recorder | None = None,
    runner: TrialRunner | None = None,
    out: Path | None = None,
) -> dict[str, Any]:
    """Runs one trial per policy and times it by stage.

    Args:
        scenario: the trial's scenario.
        index: the trial's index in a batch seeded ``seed`` (its seed is the batch's).
        seed: batch seed.
        checkpoint: the estimator for the estimate-driven policies.
        policies: the policies to time.
        recorder: writes the trial's recording (timed as ``recording``); none when None.
        runner: a trial runner (built here, outside the timing, when None).
        out: the folder the recordings are kept in; a temporary one, deleted, when None.

    Returns:
        ``trials``: one dict per policy (``policy``, ``scenario``, ``seed``, ``outcome``,
        ``simulated_s``, ``wall_s``, ``cpu_s``, ``realtime_factor``,
        ``realtime_factor_cpu``, ``stage_s``), and ``scene_build_s``.
    """
    t0 = time.perf_counter()
    runner = runner if runner is not None else TrialRunner()
    build_s = time.perf_counter() - t0
    _warm_up(
        runner,
        checkpoint,
        TrialConfig(scenario, index, trial_seed(seed, scenario, index), "oracle"),
    )
    trials = []
    with tempfile.TemporaryDirectory() as scratch:
        tmp = Path(out) if out is not None else Path(scratch)
        tmp.mkdir(parents=True, exist_ok=True)
        for name in policies:
            config = TrialConfig(scenario, index, trial_seed(seed, scenario, index), name)
            w0, c0 = time.perf_counter(), time.process_time()
            motion, description = runner.motion_for(config)
            policy = make_policy(name)
            frames_s = 0.0
            stream = None
            if policy.uses_estimate:
                f0 = time.perf_counter()
                frames = trial_frames(motion, config.seed)
                frames_s = time.perf_counter() - f0
                from twin.devices.source import SimulatedSource

                stream = SourceEstimateStream(SimulatedSource(frames), _estimator(checkpoint))
            result = runner.run(config, motion, stream, policy, description)
            r0 = time.perf_counter()
            if recorder is not None:
                recorder(result, tmp)
            record_s = time.perf_counter() - r0
            wall = time.perf_counter() - w0
            cpu = time.process_time() - c0
            stages = dict(result.stage_s)
            stages["device"] += frames_s
            stages["recording"] = record_s
            stages["other"] = max(wall - sum(stages[k] for k in STAGES), 0.0)
            simulated = float(result.log.t_s[-1])
            trials.append(
                {
                    "policy": name,
                    "scenario": scenario,
                    "seed": config.seed,
                    "outcome": result.score.outcome,
                    "recording": recorder is not None,
                    "simulated_s": round(simulated, 3),
                    "wall_s": round(wall, 3),
                    "cpu_s": round(cpu, 3),
                    "realtime_factor": round(simulated / wall, 2),
                    "realtime_factor_cpu": round(simulated / cpu, 2),
                    "stage_s": {k: round(v, 3) for k, v in stages.items()},
                }
            )
    return {"scene_build_s": round(build_s, 2), "trials": trials}
