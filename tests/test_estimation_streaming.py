"""The streaming estimator: None until H frames, then the eager model's pose per frame."""

import numpy as np
import pytest
import torch

from twin.data.normalise import Normaliser
from twin.errors import InputFormatError
from twin.estimation.checkpoint import Checkpoint, predict_m, save_checkpoint
from twin.estimation.registry import build_model
from twin.estimation.streaming import Estimate, StreamingEstimator, load_streaming_estimator

torch.set_num_threads(1)


def _ckpt(name: str) -> Checkpoint:
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    n = Normaliser(
        rng.uniform(300, 600, 32),
        rng.uniform(30, 90, 32),
        rng.normal(size=6) * 0.1,
        np.full(6, 0.05),
        1,
    )
    m = build_model(name, 32, 128).eval()
    return Checkpoint(m, name, 32, 128, n, {"elbow": 0.04, "wrist": 0.07})


@pytest.mark.parametrize(
    ("name", "fast"), [("transformer", True), ("transformer", False), ("cnn1d", True)]
)
def test_stream_matches_the_window(name, fast):
    ck = _ckpt(name)
    est = StreamingEstimator(ck, fast=fast)
    rng = np.random.default_rng(1)
    frames = np.clip(ck.normaliser.counts_mean + 40 * rng.normal(size=(140, 32)), 0, 1023)
    frames = frames.astype(np.uint16)
    outs = [est.update(f) for f in frames]
    assert all(o is None for o in outs[:127])
    assert all(isinstance(o, Estimate) for o in outs[127:])
    assert est.ready
    e = outs[139]
    window = frames[139 - 127 :].astype(np.float64)
    ref = predict_m(ck, torch.from_numpy(ck.normaliser.counts(window))[None])[0].numpy()
    np.testing.assert_allclose(e.elbow_rel_shoulder_m, ref[:3], atol=1e-5)
    np.testing.assert_allclose(e.wrist_rel_shoulder_m, ref[3:], atol=1e-5)
    assert e.elbow_rel_shoulder_m.shape == (3,)
    assert (e.elbow_uncertainty_m, e.wrist_uncertainty_m) == (0.04, 0.07)
    est.reset()
    assert not est.ready and est.update(frames[0]) is None


def test_bad_frames_are_refused():
    est = StreamingEstimator(_ckpt("transformer"))
    with pytest.raises(InputFormatError, match="32 counts"):
        est.update(np.zeros(31))
    with pytest.raises(InputFormatError, match=r"0\.\.1023"):
        est.update(np.full(32, 1024))


def test_load_by_path(tmp_path):
    save_checkpoint(tmp_path, _ckpt("transformer"))
    est = load_streaming_estimator(str(tmp_path))
    assert isinstance(est, StreamingEstimator) and est.window == 128
