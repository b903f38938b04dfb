"""Training on a channel subset (a reduced device): the model sees only those channels, the
checkpoint records them, and evaluation and streaming pick the same ones from 32-channel
input.

The data are random arrays with a learnable mapping that uses channels 3 and 7 only.
"""

import json

import numpy as np
import pytest
import torch

from twin.data.build import write_dataset
from twin.data.session import SessionArrays
from twin.errors import CheckpointError, DatasetError
from twin.estimation.checkpoint import load_checkpoint, predict_m
from twin.estimation.evaluate import evaluate_checkpoint
from twin.estimation.streaming import StreamingEstimator
from twin.estimation.train import TrainConfig, load_train_config, train_model

torch.set_num_threads(1)
H = 32
KEEP = (3, 7, 20)


def _sessions(k=4, n=500, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(k):
        counts = np.clip(rng.normal(500, 80, size=(n, 32)), 0, 1023).astype(np.uint16)
        z = (counts[:, [3, 7]] - 500.0) / 80.0
        elbow = np.stack([0.01 * z[:, 0], 0.01 * z[:, 1], np.full(n, -0.28)], axis=1)
        wrist = elbow * 2.0
        meta = {"user": "u0", "session_index": i}
        out.append(SessionArrays(np.arange(n) / 100.0, counts, elbow, wrist, meta))
    return out


CFG = TrainConfig(
    epochs=2,
    pretrain_epochs=1,
    window=H,
    train_stride=16,
    val_stride=16,
    model={"d_model": 16, "n_heads": 2, "d_ff": 32},
    channels=KEEP,
)


@pytest.fixture(scope="module")
def reduced(tmp_path_factory):
    data = tmp_path_factory.mktemp("data")
    write_dataset(data, _sessions(), seed=0, generator="test_estimation_channels")
    out = tmp_path_factory.mktemp("ckpt")
    ckpt, metrics = train_model("transformer", data, out, seed=0, cfg=CFG, progress=False)
    return data, out, ckpt, metrics


def test_the_model_reads_only_the_kept_channels(reduced):
    _, out, ckpt, metrics = reduced
    assert ckpt.n_channels == len(KEEP) and ckpt.channels == KEEP
    assert ckpt.model.project_inp.in_features == len(KEEP)
    config = json.loads((out / "config.json").read_text())
    assert config["channels"] == list(KEEP) and config["n_channels"] == len(KEEP)
    assert config["record"]["train_config"]["channels"] == list(KEEP)
    loaded = load_checkpoint(out)
    assert loaded.channels == KEEP
    assert np.isfinite(metrics["test"]["wrist_rmse_mm"])


def test_evaluation_picks_the_same_channels(reduced):
    data, out, _, metrics = reduced
    ev = evaluate_checkpoint(out, data, split="test")
    assert ev["wrist_rmse_mm"] == pytest.approx(metrics["test"]["wrist_rmse_mm"], rel=1e-6)


@pytest.mark.parametrize("fast", [True, False])
def test_streaming_takes_32_counts_and_uses_the_kept_ones(reduced, fast):
    _, out, _, _ = reduced
    ckpt = load_checkpoint(out)
    est = StreamingEstimator(ckpt, fast=fast)
    frames = _sessions(k=1, n=H + 5, seed=3)[0].counts
    outs = [est.update(f) for f in frames]
    window = frames[-H:].astype(np.float64)
    x = ckpt.normaliser.counts(window)[:, list(KEEP)]
    ref = predict_m(ckpt, torch.from_numpy(np.ascontiguousarray(x))[None])[0].numpy()
    np.testing.assert_allclose(outs[-1].wrist_rel_shoulder_m, ref[3:], atol=1e-5)
    # The other channels do not matter to a reduced device.
    est.reset()
    other = frames.copy()
    other[:, [0, 1, 2, 31]] = 1000
    again = [est.update(f) for f in other]
    np.testing.assert_allclose(again[-1].wrist_rel_shoulder_m, outs[-1].wrist_rel_shoulder_m)


def test_bad_channel_lists_are_refused(tmp_path, reduced):
    data = reduced[0]
    for bad in ((3, 3), (32,), (-1, 2)):
        cfg = TrainConfig(epochs=1, window=H, channels=bad)
        with pytest.raises(DatasetError, match="channels"):
            train_model("fcnn", data, tmp_path / "x", seed=0, cfg=cfg, progress=False)
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps({"channels": [1, 2]}))
    assert load_train_config(path).channels == (1, 2)


def test_a_checkpoint_whose_channels_disagree_with_its_shape_is_refused(tmp_path, reduced):
    _, out, _, _ = reduced
    broken = tmp_path / "broken"
    broken.mkdir()
    for f in out.iterdir():
        (broken / f.name).write_bytes(f.read_bytes())
    config = json.loads((broken / "config.json").read_text())
    config["channels"] = [1, 2]
    (broken / "config.json").write_text(json.dumps(config))
    with pytest.raises(CheckpointError, match="2 channels listed for n_channels 3"):
        load_checkpoint(broken)
