"""``twin train``, ``twin evaluate --json``, ``twin bench latency --json``, ``twin dataset``."""

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from twin.cli import app
from twin.data.build import write_dataset
from twin.data.session import SessionArrays
from twin.errors import DatasetError

torch.set_num_threads(1)
runner = CliRunner()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    rng = np.random.default_rng(0)
    sessions = [
        SessionArrays(
            np.arange(260) / 100.0,
            rng.integers(200, 800, (260, 32)),
            rng.normal(size=(260, 3)) * 0.05,
            rng.normal(size=(260, 3)) * 0.1,
            {"user": "u0", "session_index": i},
        )
        for i in range(3)
    ]
    write_dataset(d, sessions, 0, "test_estimation_cli")
    return d


def test_train_then_evaluate(dataset, tmp_path):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"epochs": 2, "pretrain_epochs": 1, "train_stride": 32}))
    out = tmp_path / "ck"
    args = ["train", "--model", "transformer", "--data", str(dataset), "--out", str(out)]
    r = runner.invoke(app, [*args, "--seed", "3", "--config", str(cfg), "--no-progress"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["metrics"]["test"]["n_windows"] == 260 - 127
    r = runner.invoke(app, ["evaluate", "--checkpoint", str(out), "--data", str(dataset), "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    for key in ("elbow_rmse_mm", "wrist_rmse_mm", "elbow_std_mm", "wrist_std_mm"):
        assert res[key] > 0
    r = runner.invoke(app, ["evaluate", "--checkpoint", str(out), "--data", str(dataset)])
    assert "elbow: RMSE" in r.output


def test_bench_latency_json():
    r = runner.invoke(app, ["bench", "latency", "--json", "--n", "30", "--no-onnx"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.output)
    keys = ("eager_p50_ms", "eager_p99_ms", "fast_p50_ms", "fast_p99_ms", "reference_eager_p50_ms")
    for key in keys:
        assert res[key] > 0
    assert res["threads"] == 1 and res["fast_max_abs_diff_m"] < 1e-5


def test_dataset_commands(dataset, tmp_path):
    r = runner.invoke(app, ["dataset", "verify", str(dataset), "--json"])
    assert r.exit_code == 0 and json.loads(r.output)["samples"] == 3 * 260
    args = ["dataset", "build", "--users", "a,b", "--sessions", "1", "--samples", "10"]
    r = runner.invoke(app, [*args, "--out", str(tmp_path), "--generator", "twin.nope:gen"])
    assert isinstance(r.exception, DatasetError) and "cannot import twin.nope" in str(r.exception)
