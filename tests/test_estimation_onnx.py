"""ONNX export of every model: onnxruntime agrees with eager within 1e-5."""

import numpy as np
import pytest
import torch

from twin.errors import CheckpointError
from twin.estimation.onnx_export import PARITY_ATOL, check_parity, export_onnx
from twin.estimation.registry import MODELS, build_model

torch.set_num_threads(1)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_parity(name, tmp_path):
    torch.manual_seed(0)
    m = build_model(name, 32, 128)
    with torch.no_grad():
        m.train()
        m(torch.randn(8, 128, 32))  # move batch-norm statistics off their defaults
    m.eval()
    path = export_onnx(m, tmp_path / f"{name}.onnx", 128)
    x = np.random.default_rng(0).normal(size=(5, 128, 32)).astype(np.float32)
    assert check_parity(m, path, x) <= PARITY_ATOL == 1e-5


def test_parity_failure_is_reported(tmp_path):
    torch.manual_seed(0)
    m = build_model("dlinear", 32, 128).eval()
    path = export_onnx(m, tmp_path / "m.onnx", 128)
    with torch.no_grad():
        m.out.bias.add_(1e-3)  # the eager model moves away from the exported one
    with pytest.raises(CheckpointError, match="differs from eager"):
        check_parity(m, path, np.zeros((1, 128, 32), np.float32))
