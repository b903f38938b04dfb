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
