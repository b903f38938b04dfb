"""Every registered model: shapes, the registry's errors, the TST's paper configuration."""

import pytest
import torch

from twin.errors import CheckpointError
from twin.estimation import transformer
from twin.estimation.registry import MODELS, build_model, config_dict, model_config

torch.set_num_threads(1)

NAMES = ["transformer", "fcnn", "cnn1d", "dlinear", "cnn_lstm", "tsmixer", "itransformer", "ridge"]


def test_registry_names_match_the_issue():
    assert sorted(MODELS) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("window", [128, 64])
def test_shapes(name, window):
    torch.manual_seed(0)
    m = build_model(name, 32, window)
    x = torch.randn(5, window, 32)
    m.train()
    assert m(x).shape == (5, 6)
    m.eval()
    with torch.no_grad():
        y = m(x)
    assert y.shape == (5, 6) and torch.isfinite(y).all()


def test_tst_paper_configuration():
    m = build_model("transformer", 32, 128)
    assert isinstance(m, transformer.Model)
    assert m.project_inp.out_features == 32 and m.pos.shape == (128, 32)
    assert len(m.layers) == 2 and m.layers[0].attn.n_heads == 8
    assert m.layers[0].ffn.lin1.out_features == 128
    for head in (m.elbow_head, m.wrist_head):
        lin = [x for x in head if isinstance(x, torch.nn.Linear)]
        assert [(x.in_features, x.out_features) for x in lin] == [(32 * 128, 32), (32, 10), (10, 3)]
        drops = [x.p for x in head if isinstance(x, torch.nn.Dropout)]
        assert drops == [0.2, 0.2]
    assert m.reconstruct(torch.randn(2, 128, 32)).shape == (2, 128, 32)


def test_registry_errors_and_params():
    with pytest.raises(CheckpointError, match="unknown model 'lstm'"):
        build_model("lstm", 32, 128)
    with pytest.raises(CheckpointError, match=r"no parameter\(s\) \['width'\]"):
        build_model("fcnn", 32, 128, {"width": 3})
    cfg = model_config("transformer", {"head_hidden": [16, 8], "d_model": 16})
    assert cfg.head_hidden == (16, 8)
    assert config_dict(cfg)["head_hidden"] == [16, 8]
    m = build_model("transformer", 32, 128, {"head_hidden": [16, 8], "d_model": 16})
    assert m(torch.randn(1, 128, 32)).shape == (1, 6)


@pytest.mark.parametrize("norm", ["batch", "layer"])
@pytest.mark.parametrize("readout", ["flatten", "mean", "last"])
def test_tst_norm_and_readout_options(norm, readout):
    torch.manual_seed(0)
    m = build_model("transformer", 32, 128, {"norm": norm, "readout": readout})
    kind = torch.nn.BatchNorm1d if norm == "batch" else torch.nn.LayerNorm
    assert sum(isinstance(x, kind) for x in m.modules()) == 4  # two per encoder layer
    first = next(x for x in m.elbow_head if isinstance(x, torch.nn.Linear))
    assert first.in_features == (32 * 128 if readout == "flatten" else 32)
    m.eval()
    x = torch.randn(3, 128, 32)
    with torch.no_grad():
        y = m(x)
        h = m.encode(x)  # (B, H, d): what each read-out hands the heads
        features = {"flatten": h.flatten(1), "mean": h.mean(1), "last": h[:, -1]}[readout]
        assert torch.allclose(y[:, :3], m.elbow_head(features))
        assert torch.allclose(y[:, 3:], m.wrist_head(features))
    assert y.shape == (3, 6) and torch.isfinite(y).all()


def test_tst_refuses_unknown_norm_and_readout():
    with pytest.raises(ValueError, match="unknown norm 'group'"):
        build_model("transformer", 32, 128, {"norm": "group"})
    with pytest.raises(ValueError, match="unknown readout 'max'"):
        build_model("transformer", 32, 128, {"readout": "max"})


def test_tst_convolutional_embedding_sees_only_its_kernel():
    torch.manual_seed(0)
    m = build_model("transformer", 32, 128, {"embed_kernel": 5})
    assert isinstance(m.project_inp, torch.nn.Conv1d)
    x = torch.randn(2, 128, 32)
    bumped = x.clone()
    bumped[:, 60] += 1.0
    with torch.no_grad():
        moved = (m.embed(bumped) - m.embed(x)).abs().amax(dim=(0, 2))
    # Step 60 reaches steps 58-62 of the embedding and no others.
    assert (moved[58:63] > 0).all()
    assert moved[:58].max() == 0 and moved[63:].max() == 0
    y = m(x)
    assert y.shape == (2, 6) and torch.isfinite(y).all()
    linear = build_model("transformer", 32, 128)
    assert isinstance(linear.project_inp, torch.nn.Linear)  # kernel 1: mvts's projection


@pytest.mark.parametrize("kernel", [0, 4])
def test_tst_refuses_an_even_or_empty_embedding_kernel(kernel):
    with pytest.raises(ValueError, match="embed_kernel must be an odd number"):
        build_model("transformer", 32, 128, {"embed_kernel": kernel})


def test_tst_head_dropout_sits_where_the_config_says():
    hidden = build_model("transformer", 32, 128, {"readout": "mean"})
    kinds = [type(m).__name__ for m in hidden.elbow_head]
    assert kinds == ["Linear", "ReLU", "Dropout", "Linear", "ReLU", "Dropout", "Linear"]
    on_input = build_model("transformer", 32, 128, {"readout": "mean", "head_dropout_at": "input"})
    kinds = [type(m).__name__ for m in on_input.wrist_head]
    assert kinds == ["Dropout", "Linear", "ReLU", "Linear", "ReLU", "Linear"]
    assert on_input.wrist_head[0].p == 0.2
    # In training the input dropout zeroes whole input features of the head.
    torch.manual_seed(0)
    on_input.train()
    first = on_input.wrist_head[0](torch.ones(4, 32))
    assert (first == 0).any() and torch.allclose(first[first != 0], torch.tensor(1 / 0.8))


def test_tst_refuses_an_unknown_head_dropout_place():
    with pytest.raises(ValueError, match="unknown head dropout place 'output'"):
        build_model("transformer", 32, 128, {"head_dropout_at": "output"})
