"""The Ray backend on a local Ray runtime of 2 CPUs: the same sessions and trials as the
local backend for the same seeds, and an interrupted batch that resumes without redoing
finished trials. The sessions come from the twin's FMG device model, the trials from the
MuJoCo workstation.
"""

import json

import pytest
import ray
from typer.testing import CliRunner

from twin.cli import app
from twin.data.build import build_dataset
from twin.data.manifest import read_manifest
from twin.hri.batch import BatchSpec, run_batch, trial_path


@pytest.fixture(scope="module", autouse=True)
def ray_runtime():
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RAY_USAGE_STATS_ENABLED", "0")  # no usage reporting
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
        yield
        ray.shutdown()


def test_dataset_build_on_ray_matches_local_and_resumes(tmp_path):
    args = (["train"], 3, 200, 11)
    local = build_dataset(tmp_path / "local", *args, workers=1, progress=False)
    cli = ["dataset", "build", "--users", "train", "--sessions", "3", "--samples", "200"]
    cli += ["--seed", "11", "--out", str(tmp_path / "ray"), "--workers", "2", "--no-progress"]
    result = CliRunner().invoke(app, [*cli, "--backend", "ray"])
    assert result.exit_code == 0, result.output
    on_ray = read_manifest(tmp_path / "ray")
    assert [(e.key, e.seed, e.sha256) for e in on_ray.sessions] == [
        (e.key, e.seed, e.sha256) for e in local.sessions
    ]
    # A second run finds every session built: nothing is generated or rewritten.
    files = sorted((tmp_path / "ray").glob("*.npz"))
    mtimes = [p.stat().st_mtime_ns for p in files]
    again = build_dataset(tmp_path / "ray", *args, workers=2, progress=False, backend="ray")
    assert [p.stat().st_mtime_ns for p in files] == mtimes
    assert again.sessions == on_ray.sessions


class StopBatchError(Exception):
    """Stands for Ctrl-C arriving after the first trial was written."""


def _outcomes(summaries: list[dict]) -> list[dict]:
    return [{k: v for k, v in s.items() if k != "wall_time_s"} for s in summaries]


def test_trial_batch_on_ray_matches_local_and_resumes_after_interrupt(tmp_path):
    spec = BatchSpec("blocking", 2, "oracle", 4)
    local = run_batch(spec, tmp_path / "local", workers=1)

    def stop_after_first(done: int, total: int) -> None:
        if done == 1:
            raise StopBatchError

    out = tmp_path / "ray"
    with pytest.raises(StopBatchError):
        run_batch(spec, out, 2, stop_after_first, backend="ray")
    kept = sorted((out / "trials").glob("*.json"))
    assert len(kept) == 1  # the other trial was cancelled, not written
    kept_mtime = kept[0].stat().st_mtime_ns

    calls: list[tuple[int, int]] = []
    resumed = run_batch(spec, out, 2, lambda d, t: calls.append((d, t)), backend="ray")
    assert calls == [(1, 2), (2, 2)]  # one trial found done, one run
    assert kept[0].stat().st_mtime_ns == kept_mtime
    assert _outcomes(resumed) == _outcomes(local)
    for c in spec.configs():
        assert json.loads(trial_path(out, c).read_text())["seed"] == c.seed
