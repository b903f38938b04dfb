"""Checkpoints: exact save/load round trip for every model, by name, clear errors."""

import json

import numpy as np
import pytest
import torch

from twin.data.normalise import Normaliser
from twin.errors import CheckpointError
from twin.estimation import checkpoint as ckpt_mod
from twin.estimation.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from twin.estimation.registry import MODELS, build_model

torch.set_num_threads(1)


def _normaliser() -> Normaliser:
    rng = np.random.default_rng(0)
    return Normaliser(
        rng.uniform(200, 600, 32), rng.uniform(20, 80, 32), rng.normal(size=6), np.ones(6), 10
    )


def _trained_looking(name: str) -> torch.nn.Module:
    """Random weights and, for batch-norm models, moved running statistics."""
    torch.manual_seed(1)
    m = build_model(name, 32, 128)
    with torch.no_grad():
        for p in m.parameters():
            p.add_(torch.randn_like(p) * 0.01)
        m.train()
        m(torch.randn(8, 128, 32) * 2 + 1)
    return m.eval()


@pytest.mark.parametrize("name", sorted(MODELS))
def test_round_trip_is_bitwise_exact(name, tmp_path):
    m = _trained_looking(name)
    ck = Checkpoint(m, name, 32, 128, _normaliser(), {"elbow": 0.05, "wrist": 0.1}, {"seed": 3})
    save_checkpoint(tmp_path, ck, "# card\n")
    loaded = load_checkpoint(tmp_path)
    x = torch.randn(4, 128, 32)
    with torch.no_grad():
        assert torch.equal(m(x), loaded.model(x))
    assert not loaded.model.training
    assert loaded.name == name and loaded.record == {"seed": 3}
    assert loaded.uncertainty_m == {"elbow": 0.05, "wrist": 0.1}
    np.testing.assert_array_equal(loaded.normaliser.counts_std, ck.normaliser.counts_std)
    for key, value in m.state_dict().items():
        assert torch.equal(value, loaded.model.state_dict()[key]), key


def test_errors_name_the_problem(tmp_path):
    m = build_model("fcnn", 32, 128)
    save_checkpoint(tmp_path, Checkpoint(m, "fcnn", 32, 128, _normaliser()))
    cfg_path = tmp_path / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg_path.write_text(json.dumps({**cfg, "params": {"hidden": [128, 64], "dropout": 0.2}}))
    with pytest.raises(CheckpointError, match="weights do not fit a fcnn"):
        load_checkpoint(tmp_path)
    cfg_path.write_text(json.dumps({**cfg, "checkpoint_version": 0}))
    with pytest.raises(CheckpointError, match="checkpoint_version 0"):
        load_checkpoint(tmp_path)
    (tmp_path / "normaliser.json").unlink()
    with pytest.raises(CheckpointError, match=r"missing \['normaliser.json'\]"):
        load_checkpoint(tmp_path)
    with pytest.raises(CheckpointError, match="neither a folder nor a shipped name"):
        load_checkpoint(tmp_path / "nowhere")


def test_shipped_names_resolve(tmp_path, monkeypatch):
    monkeypatch.setattr(ckpt_mod, "CHECKPOINTS_DIR", tmp_path)
    with pytest.raises(CheckpointError, match=r"shipped in .*: none yet"):
        load_checkpoint("default")
    m = build_model("dlinear", 32, 128)
    save_checkpoint(tmp_path / "default", Checkpoint(m, "dlinear", 32, 128, _normaliser()))
    assert load_checkpoint("default").name == "dlinear"


def test_custom_parameters_survive(tmp_path):
    m = build_model("cnn1d", 32, 128, {"channels": [16, 16], "kernel": 3})
    save_checkpoint(tmp_path, Checkpoint(m.eval(), "cnn1d", 32, 128, _normaliser()))
    cfg = json.loads((tmp_path / "config.json").read_text())
    assert cfg["params"]["channels"] == [16, 16] and cfg["params"]["kernel"] == 3
    assert load_checkpoint(tmp_path).model.cfg.channels == (16, 16)


def test_named_choices_survive_and_bad_ones_are_refused(tmp_path):
    m = build_model("transformer", 32, 128, {"norm": "layer", "readout": "mean"})
    save_checkpoint(tmp_path, Checkpoint(m.eval(), "transformer", 32, 128, _normaliser()))
    back = load_checkpoint(tmp_path).model
    assert (back.cfg.norm, back.cfg.readout) == ("layer", "mean")
    cfg = json.loads((tmp_path / "config.json").read_text())
    for bad, message in [("group", "cannot build a 'transformer'"), ("a b", "not a choice name")]:
        edited = {**cfg, "params": {**cfg["params"], "norm": bad}}
        (tmp_path / "config.json").write_text(json.dumps(edited))
        with pytest.raises(CheckpointError, match=message):
            load_checkpoint(tmp_path)


def _saved_fcnn(path):
    m = build_model("fcnn", 32, 128)
    save_checkpoint(path, Checkpoint(m, "fcnn", 32, 128, _normaliser()))
    return json.loads((path / "config.json").read_text())


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"window": 10**9}, r"window 1000000000 outside 1\.\.1024"),
        ({"window": 0}, r"window 0 outside"),
        ({"n_channels": 33}, r"n_channels 33 outside 1\.\.32"),
        ({"n_channels": 2, "channels": [-1, 3]}, r"channel -1 outside 0\.\.31"),
        ({"n_channels": 2, "channels": [3, 3]}, r"channels \[3, 3\] repeat a channel"),
        ({"params": {"hidden": [10**7], "dropout": 0.2}}, r"params\.hidden = \[10000000\]"),
        ({"params": {"hidden": [64], "dropout": float("nan")}}, r"params\.dropout = nan"),
        ({"params": "big"}, r"params must be a JSON object"),
    ],
    ids=["huge-window", "zero-window", "channels", "negative", "duplicate", "width", "nan", "str"],
)
def test_out_of_range_configs_are_refused(tmp_path, edit, message):
    cfg = _saved_fcnn(tmp_path)
    (tmp_path / "config.json").write_text(json.dumps({**cfg, **edit}))
    with pytest.raises(CheckpointError, match=message):
        load_checkpoint(tmp_path)


def test_config_that_is_not_an_object_is_refused(tmp_path):
    _saved_fcnn(tmp_path)
    (tmp_path / "config.json").write_text("[1]")
    with pytest.raises(CheckpointError, match="not a JSON object"):
        load_checkpoint(tmp_path)


def test_nan_normaliser_is_refused(tmp_path):
    _saved_fcnn(tmp_path)
    norm = json.loads((tmp_path / "normaliser.json").read_text())
    norm["counts_std"][4] = float("nan")
    (tmp_path / "normaliser.json").write_text(json.dumps(norm))
    with pytest.raises(CheckpointError, match=r"counts_std\[4\] is not finite"):
        load_checkpoint(tmp_path)


def test_tampered_or_nan_weights_are_refused(tmp_path):
    from safetensors.torch import load_file, save_file

    cfg = _saved_fcnn(tmp_path)
    assert len(cfg["weights_sha256"]) == 64
    weights = tmp_path / "model.safetensors"
    state = load_file(weights)
    key = sorted(state)[0]
    state[key] = state[key] + 1e-3
    save_file(state, weights)
    with pytest.raises(CheckpointError, match=r"sha256 differs from config\.json"):
        load_checkpoint(tmp_path)
    state[key][0] = float("nan")
    save_file(state, weights)
    del cfg["weights_sha256"]  # an older checkpoint without a digest: still checked for NaN
    (tmp_path / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match=rf"tensor '{key}' holds NaN or inf"):
        load_checkpoint(tmp_path)


def test_shipped_default_carries_its_weights_digest():
    from twin.estimation.checkpoint import CHECKPOINTS_DIR
    from twin.io import sha256_file

    cfg = json.loads((CHECKPOINTS_DIR / "default" / "config.json").read_text())
    assert cfg["weights_sha256"] == sha256_file(CHECKPOINTS_DIR / "default" / "model.safetensors")
