"""Training: loss falls on a learnable set, determinism, the normaliser sees train only,
checkpoint contents, config files.

The data are random arrays written by this test with a learnable mapping: the pose is a
fixed random linear map of the window's mean counts.
"""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from twin.data.build import write_dataset
from twin.data.normalise import Normaliser
from twin.data.session import SessionArrays
from twin.errors import DatasetError
from twin.estimation.checkpoint import load_checkpoint
from twin.estimation.train import (
    TrainConfig,
    _donning_augment,
    load_train_config,
    plateau_schedule,
    prepare_data,
    train_model,
)

torch.set_num_threads(1)
# A short window keeps these tests fast; the paper's H=128 is tested for shapes elsewhere.
H = 32


def learnable_sessions(users=("u0", "u1"), k=4, n=700, seed=0, val_test_offset=0.0):
    """Smooth random counts; pose = A @ mean of the last H samples (normalised scale)."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(32, 6)) * 0.02
    out = []
    for u in users:
        for i in range(k):
            z = np.zeros((n, 32))
            noise = rng.normal(size=(n, 32))
            for t in range(1, n):
                z[t] = 0.97 * z[t - 1] + 0.25 * noise[t]
            shift = val_test_offset if i < 2 else 0.0
            counts = np.clip(np.rint(500 + 100 * z + shift), 0, 1023).astype(int)
            c = np.cumsum(np.vstack([np.zeros((1, 32)), (counts - 500) / 100]), axis=0)
            t = np.arange(n)
            lo = np.maximum(t - H + 1, 0)
            mean = (c[t + 1] - c[lo]) / (t + 1 - lo)[:, None]
            pose = mean @ a + np.array([0.0, -0.05, -0.28, 0.05, -0.1, -0.5])
            out.append(
                SessionArrays(
                    t / 100.0, counts, pose[:, :3], pose[:, 3:], {"user": u, "session_index": i}
                )
            )
    return out


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    d = tmp_path_factory.mktemp("learnable")
    write_dataset(d, learnable_sessions(), seed=0, generator="test_estimation_train")
    return d


FAST = TrainConfig(
    epochs=10, pretrain_epochs=3, window=H, train_stride=8, val_stride=8, patience=10
)


def test_transformer_loss_falls_and_checkpoint_is_complete(dataset, tmp_path):
    ckpt, metrics = train_model("transformer", dataset, tmp_path / "ck", 0, FAST, progress=False)
    phases = ckpt.record["phases"]
    pre = [h["train_loss"] for h in phases["pretrain"]["history"]]
    sup = [h["train_loss"] for h in phases["supervised"]["history"]]
    assert pre[-1] < pre[0]
    assert sup[-1] < 0.5 * sup[0]
    assert len(sup) == 10  # a few dozen steps: 10 epochs of ~11 batches
    # It generalises to the held-out validation sessions, too.
    val = [h["val_loss"] for h in phases["supervised"]["history"]]
    assert val[-1] < 0.7 * val[0]
    assert metrics["test"]["n_windows"] == 2 * (700 - H + 1)  # stride 1 on 2 test sessions
    files = sorted(p.name for p in (tmp_path / "ck").iterdir())
    assert files == ["config.json", "model.safetensors", "model_card.md", "normaliser.json"]
    card = (tmp_path / "ck" / "model_card.md").read_text()
    assert "seed 0" in card and "elbow RMSE" in card
    cfg = json.loads((tmp_path / "ck" / "config.json").read_text())
    assert cfg["record"]["split"]["kind"] == "by_session"
    assert cfg["uncertainty_m"]["elbow"] == pytest.approx(metrics["val"]["elbow_rmse_mm"] / 1000)
    assert load_checkpoint(tmp_path / "ck").uncertainty_m == ckpt.uncertainty_m


def test_training_is_deterministic(dataset, tmp_path):
    cfg = TrainConfig(epochs=3, window=H, train_stride=16)
    train_model("dlinear", dataset, tmp_path / "a", 7, cfg, progress=False)
    train_model("dlinear", dataset, tmp_path / "b", 7, cfg, progress=False)
    train_model("dlinear", dataset, tmp_path / "c", 8, cfg, progress=False)
    a, b, c = ((tmp_path / x / "model.safetensors").read_bytes() for x in "abc")
    assert a == b
    assert a != c


def test_jittered_windows_are_seeded_and_change_what_training_sees(dataset, tmp_path):
    cfg = TrainConfig(epochs=2, window=H, train_stride=16, train_jitter=True)
    plain = TrainConfig(epochs=2, window=H, train_stride=16)
    for name, c in (("a", cfg), ("b", cfg), ("p", plain)):
        train_model("dlinear", dataset, tmp_path / name, 7, c, progress=False)
    a, b, p = ((tmp_path / x / "model.safetensors").read_bytes() for x in "abp")
    assert a == b  # the shifts come from the seeded stream
    assert a != p


def test_donning_augmentation_is_seeded_and_changes_what_training_sees(dataset, tmp_path):
    aug = TrainConfig(epochs=2, window=H, train_stride=16, train_offset_sd=0.3, train_gain_sd=0.1)
    plain = TrainConfig(epochs=2, window=H, train_stride=16)
    for name, c in (("a", aug), ("b", aug), ("p", plain)):
        train_model("dlinear", dataset, tmp_path / name, 7, c, progress=False)
    a, b, p = ((tmp_path / x / "model.safetensors").read_bytes() for x in "abp")
    assert a == b
    assert a != p


def test_donning_augmentation_is_one_gain_and_offset_per_window_and_channel():
    x = np.random.default_rng(0).normal(size=(4, 16, 32)).astype(np.float32)
    cfg = TrainConfig(train_offset_sd=0.5, train_gain_sd=0.2)
    y = _donning_augment(np.random.default_rng(1), x, cfg)
    assert y.dtype == np.float32 and y.shape == x.shape
    # y = g x + o with (g, o) constant along time: a straight line per (window, channel).
    for w in range(4):
        for c in range(32):
            g, o = np.polyfit(x[w, :, c], y[w, :, c], 1)
            np.testing.assert_allclose(g * x[w, :, c] + o, y[w, :, c], atol=1e-5)
    assert not np.allclose(y, x)


def test_negative_augmentation_sd_is_refused(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"train_offset_sd": -0.1}))
    with pytest.raises(DatasetError, match="train_offset_sd"):
        load_train_config(path)


def test_the_plateau_schedule_cuts_the_rate_after_patience_epochs_without_a_fall():
    opt = torch.optim.AdamW([torch.nn.Parameter(torch.zeros(1))], lr=1e-3)
    assert plateau_schedule(opt, TrainConfig()) is None  # off by default
    sched = plateau_schedule(opt, TrainConfig(lr_plateau_patience=2, lr_plateau_factor=0.5))
    lrs = []
    for val_loss in (1.0, 0.9, 0.9, 0.9, 0.8, 0.8, 0.8):
        sched.step(val_loss)
        lrs.append(opt.param_groups[0]["lr"])
    # Two epochs without a fall (0.9 twice after 0.9) cut it; an equal loss is no gain.
    np.testing.assert_allclose(lrs, [1e-3, 1e-3, 1e-3, 5e-4, 5e-4, 5e-4, 2.5e-4])


@pytest.mark.parametrize(
    ("key", "value"),
    [("lr_plateau_factor", 1.0), ("lr_plateau_factor", 0), ("lr_plateau_patience", -1),
     ("lr_plateau_patience", 1.5)],
)  # fmt: skip
def test_bad_plateau_settings_are_refused(tmp_path, key, value):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({key: value}))
    with pytest.raises(DatasetError, match=key):
        load_train_config(path)


def test_every_shipped_benchmark_config_loads_and_is_documented():
    folder = Path(__file__).resolve().parents[1] / "benchmarks" / "configs"
    readme = (folder / "README.md").read_text()
    configs = sorted(folder.glob("*.json"))
    assert configs
    for path in configs:
        load_train_config(path)  # unknown keys or bad values raise, naming the file
        assert f"`{path.name}`" in readme, f"{path.name} is not described in the README"


def test_ridge_fits_the_linear_map(dataset, tmp_path):
    cfg = TrainConfig(window=H, train_stride=4)
    _, metrics = train_model("ridge", dataset, tmp_path / "r", 0, cfg, progress=False)
    assert metrics["test"]["elbow_rmse_mm"] < 5.0  # the map is exactly linear in the window


def test_normaliser_sees_training_sessions_only(tmp_path):
    # Sessions 0 and 1 of each user are shifted by +300 counts; with n_val=n_test=1 and
    # four sessions per user, at least one shifted session per user is outside train.
    write_dataset(tmp_path, learnable_sessions(val_test_offset=300.0), 0, "t")
    data = prepare_data(tmp_path, TrainConfig(), seed=0)
    train_keys = set(data.split.train)
    from twin.data.manifest import load_session, read_manifest

    m = read_manifest(tmp_path)
    train = [load_session(tmp_path, e) for e in m.sessions if e.key in train_keys]
    every = [load_session(tmp_path, e) for e in m.sessions]
    expected = Normaliser.fit(train)
    np.testing.assert_array_equal(data.normaliser.counts_mean, expected.counts_mean)
    assert np.abs(Normaliser.fit(every).counts_mean - expected.counts_mean).min() > 10
    assert data.normaliser.n_samples == sum(len(s) for s in train)


def test_config_file(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"lr": 3e-4, "model": {"d_model": 16}, "test_users": ["u1"]}))
    cfg = load_train_config(path)
    assert cfg.lr == 3e-4 and cfg.model == {"d_model": 16} and cfg.test_users == ("u1",)
    assert cfg.batch_size == 32 and cfg.weight_decay == 5e-5
    path.write_text(json.dumps({"learning_rate": 1}))
    with pytest.raises(DatasetError, match=r"unknown training key\(s\) \['learning_rate'\]"):
        load_train_config(path)
