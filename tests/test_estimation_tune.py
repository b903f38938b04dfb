"""Tuning: the search space, seeded sampling, median stopping, and `twin tune` on Ray
writing a best config that `twin train` then uses, without ever reading a test session.

The tiny dataset comes from the twin's FMG device model (one user, four donnings); the
trials train the paper's Transformer for a few epochs on 32-sample windows.
"""

import json
import shutil

import pytest
import ray
from typer.testing import CliRunner

from twin.cli import app
from twin.data.build import build_dataset
from twin.data.manifest import read_manifest
from twin.estimation.checkpoint import load_checkpoint
from twin.estimation.train import TrainConfig, make_split
from twin.estimation.tune import (
    MedianStopper,
    TuneError,
    sample_configs,
    search_space,
    tune_model,
)

BASE = {
    "window": 32,
    "train_stride": 16,
    "val_stride": 16,
    "epochs": 3,
    "patience": 3,
    "pretrain_epochs": 1,
}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("tune_data")
    build_dataset(d, ["train"], 4, 240, seed=2, progress=False)
    return d


@pytest.fixture(scope="module")
def base_config(tmp_path_factory):
    path = tmp_path_factory.mktemp("tune_cfg") / "base.json"
    path.write_text(json.dumps(BASE))
    return path


def test_search_space_follows_the_model_and_the_fixed_keys():
    keys = [p.key for p in search_space("transformer")]
    assert keys == [
        "lr",
        "weight_decay",
        "batch_size",
        "window",
        "model.d_model",
        "model.n_layers",
        "model.n_heads",
        "model.dropout",
    ]
    assert [p.key for p in search_space("ridge")] == ["window", "model.alpha"]
    assert "model.d_model" not in [p.key for p in search_space("fcnn")]
    assert [p.key for p in search_space("transformer", {"window", "lr", "model.dropout"})] == [
        "weight_decay",
        "batch_size",
        "model.d_model",
        "model.n_layers",
        "model.n_heads",
    ]


def test_sampling_is_seeded_and_heads_divide_d_model():
    space = search_space("transformer")
    a, b, c = (sample_configs(space, 20, s) for s in (3, 3, 4))
    assert a == b and a != c
    for cfg in a:
        assert cfg["model.d_model"] % cfg["model.n_heads"] == 0
        assert 1e-4 <= cfg["lr"] <= 3e-3 and cfg["window"] in (64, 128, 192)


def test_median_stopping_stops_a_trial_worse_than_the_median():
    stopper = MedianStopper(grace=2)
    for losses in ([1.0, 0.8, 0.6], [1.2, 0.9, 0.7]):
        hook, finish = stopper.hook()
        assert not any(hook({"epoch": e, "best_val_loss": v}) for e, v in enumerate(losses))
        assert not finish()
    hook, finish = stopper.hook()
    assert not hook({"epoch": 0, "best_val_loss": 5.0})  # within the grace epochs
    assert hook({"epoch": 1, "best_val_loss": 2.0})  # median of 0.8, 0.9 is 0.85
    assert finish()
    hook, finish = stopper.hook()
    assert not hook({"epoch": 1, "best_val_loss": 0.84})


def test_tuning_needs_validation_sessions(dataset, tmp_path):
    cfg = tmp_path / "no_val.json"
    cfg.write_text(json.dumps({**BASE, "n_val": 0}))
    with pytest.raises(TuneError, match="n_val >= 1"):
        tune_model("transformer", dataset, 2, tmp_path / "t", config=cfg, progress=False)


def test_twin_tune_on_ray_writes_a_best_config_that_twin_train_uses(
    dataset, base_config, tmp_path, monkeypatch
):
    # The tuning copy of the dataset lacks its test session: reading it would fail.
    split = make_split(read_manifest(dataset), TrainConfig(**BASE), seed=0)
    assert len(split.test) == 1 and len(split.val) == 1
    tuning_data = tmp_path / "data_without_test"
    shutil.copytree(dataset, tuning_data)
    test_entry = next(e for e in read_manifest(dataset).sessions if e.key == split.test[0])
    (tuning_data / test_entry.file).unlink()

    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")  # no usage reporting
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        args = ["tune", "--model", "transformer", "--data", str(tuning_data), "--trials", "3"]
        args += ["--out", str(tmp_path / "tune"), "--config", str(base_config)]
        result = CliRunner().invoke(app, [*args, "--backend", "ray", "--no-progress"])
    finally:
        ray.shutdown()
    assert result.exit_code == 0, result.output
    assert "| trial | lr |" in result.output

    trials = json.loads((tmp_path / "tune" / "trials.json").read_text())
    assert trials["backend"] == "ray" and trials["early_stopping"] == "asha"
    assert trials["held_out_test_sessions"] == list(split.test)
    assert split.test[0] not in trials["sessions"]["train"] + trials["sessions"]["val"]
    assert len(trials["trials"]) == 3
    best = trials["trials"][trials["best_trial"]]
    assert not best["stopped_early"] and best["val_rmse_mm"] > 0
    finished = [t["val_rmse_mm"] for t in trials["trials"] if not t["stopped_early"]]
    assert best["val_rmse_mm"] == min(finished)

    best_cfg = json.loads((tmp_path / "tune" / "best_config.json").read_text())
    for key, value in best["params"].items():
        if key.startswith("model."):
            assert best_cfg["model"][key.removeprefix("model.")] == value
        else:
            assert best_cfg[key] == value
    assert {k: best_cfg[k] for k in BASE} == BASE  # the base config's keys held fixed

    # `twin train` on the full dataset with the same seed: same split, same configuration,
    # so the same validation score as the tuning trial, and a test score on the held-out
    # session.
    ck = tmp_path / "ck"
    args = ["train", "--model", "transformer", "--data", str(dataset), "--out", str(ck)]
    result = CliRunner().invoke(
        app, [*args, "--config", str(tmp_path / "tune" / "best_config.json"), "--no-progress"]
    )
    assert result.exit_code == 0, result.output
    record = load_checkpoint(ck).record
    assert record["train_config"]["lr"] == best["params"]["lr"]
    assert record["train_config"]["model"]["d_model"] == best["params"]["model.d_model"]
    assert record["split"]["test"] == list(split.test)
    val = record["metrics"]["val"]
    assert val["elbow_rmse_mm"] == pytest.approx(best["val_elbow_rmse_mm"], rel=1e-6)
    assert val["wrist_rmse_mm"] == pytest.approx(best["val_wrist_rmse_mm"], rel=1e-6)
    assert "test" in record["metrics"]


def test_local_tune_runs_the_same_configurations_in_turn(dataset, base_config, tmp_path):
    result = tune_model(
        "transformer", dataset, 3, tmp_path / "local", seed=0, config=base_config, progress=False
    )
    assert result["early_stopping"] == "median"
    space = search_space("transformer", set(BASE))
    assert [t["params"] for t in result["trials"]] == sample_configs(space, 3, 0)
    # The first two trials have no earlier ones to compare with: they always finish.
    assert [t["stopped_early"] for t in result["trials"][:2]] == [False, False]
    assert (tmp_path / "local" / "summary.md").read_text().count("\n| ") == 4
