"""Fine-tuning for transfer: only the last layer of each FC head moves, the loss falls at a
learning rate that lets it, and the reference checkpoint is left as it was."""

import numpy as np
import pytest
import torch

from twin.data.normalise import Normaliser
from twin.data.session import SessionArrays
from twin.estimation.checkpoint import Checkpoint
from twin.estimation.registry import build_model
from twin.reproduce.transfer import FT_LR, fine_tune, last_fc_layers

torch.set_num_threads(1)
H = 32


def _ckpt(name="transformer"):
    torch.manual_seed(0)
    model = build_model(name, 32, H, {"d_model": 16, "n_heads": 2, "d_ff": 32} if name ==
                        "transformer" else {}).eval()  # fmt: skip
    n = Normaliser(np.full(32, 500.0), np.full(32, 80.0), np.zeros(6), np.full(6, 0.1), 1)
    return Checkpoint(model, name, 32, H, n)


def _sessions(n=400, seed=0):
    rng = np.random.default_rng(seed)
    counts = np.clip(rng.normal(500, 80, size=(n, 32)), 0, 1023).astype(np.uint16)
    elbow = np.full((n, 3), 0.05) + 0.02 * (counts[:, :3] - 500.0) / 80.0
    return [SessionArrays(np.arange(n) / 100.0, counts, elbow, 2 * elbow, {})]


def test_only_the_last_head_layers_change_and_the_reference_stays():
    ref = _ckpt()
    before = {k: v.clone() for k, v in ref.model.state_dict().items()}
    tuned, losses = fine_tune(ref, _sessions(), epochs=3, seed=1, lr=1e-2)
    for k, v in ref.model.state_dict().items():
        assert torch.equal(v, before[k]), f"the reference's {k} changed"
    moved = {k for k, v in tuned.model.state_dict().items() if not torch.equal(v, before[k])}
    assert moved == {
        "elbow_head.6.weight", "elbow_head.6.bias", "wrist_head.6.weight", "wrist_head.6.bias"
    }  # fmt: skip
    assert tuned.model.elbow_head[6] is last_fc_layers(tuned.model)[0]
    assert losses[-1] < losses[0] and np.isfinite(losses).all()
    assert tuned.normaliser is ref.normaliser and not tuned.model.training


def test_the_papers_learning_rate_moves_the_layers_only_a_little():
    ref = _ckpt()
    tuned, _ = fine_tune(ref, _sessions(), epochs=1, seed=1, lr=FT_LR)
    w0, w1 = ref.model.wrist_head[-1].weight, tuned.model.wrist_head[-1].weight
    steps = -(-len(range(H - 1, 400, 8)) // 32)
    delta = (w1 - w0).abs().max().item()
    assert 0 < delta <= 1.01 * FT_LR * steps  # Adam moves a weight at most ~lr per step


def test_fine_tuning_is_for_the_transformer():
    with pytest.raises(TypeError, match="Transformer"):
        fine_tune(_ckpt("fcnn"), _sessions(), epochs=1, seed=0)
