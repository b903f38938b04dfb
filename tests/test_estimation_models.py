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
