"""Metrics in mm (Euclidean RMSE, std, per axis, p90) and checkpoint evaluation."""

import numpy as np
import pytest
import torch

from twin.data.build import write_dataset
from twin.data.normalise import Normaliser
from twin.data.session import SessionArrays
from twin.errors import DatasetError
from twin.estimation.checkpoint import Checkpoint, load_checkpoint, save_checkpoint
from twin.estimation.evaluate import (
    evaluate_checkpoint,
    pose_metrics,
    predict_checkpoints,
    predict_windows,
)
from twin.estimation.registry import build_model

torch.set_num_threads(1)


def test_metrics_on_known_errors():
    true = np.zeros((4, 6))
    pred = np.zeros((4, 6))
    pred[:, :3] = [0.003, 0.004, 0.0]  # 5 mm everywhere for the elbow
    pred[:, 3:] = [[0.01, 0, 0], [0.01, 0, 0], [-0.02, 0, 0], [0.0, 0.0, 0.0]]
    m = pose_metrics(pred, true)
    assert m["elbow_rmse_mm"] == pytest.approx(5.0)
    assert m["elbow_std_mm"] == pytest.approx(0.0, abs=1e-9)
    assert m["elbow_x_rmse_mm"] == pytest.approx(3.0) and m["elbow_z_rmse_mm"] == 0.0
    assert m["wrist_rmse_mm"] == pytest.approx(np.sqrt((100 + 100 + 400) / 4))
    assert m["wrist_mean_mm"] == pytest.approx(10.0)
    assert m["wrist_std_mm"] == pytest.approx(np.std([10, 10, 20, 0]))
    assert m["wrist_p90_mm"] == pytest.approx(np.percentile([10, 10, 20, 0], 90))
    assert m["n_windows"] == 4


def _random_sessions(seed: int) -> list[SessionArrays]:
    """Three 300-sample sessions of one user with random counts and poses."""
    rng = np.random.default_rng(seed)
    return [
        SessionArrays(
            np.arange(300) / 100.0,
            rng.integers(300, 700, (300, 32)),
            rng.normal(size=(300, 3)) * 0.05,
            rng.normal(size=(300, 3)) * 0.1,
            {"user": "u0", "session_index": i},
        )
        for i in range(3)
    ]


@pytest.mark.parametrize("name", ["transformer", "dlinear"])
def test_evaluate_checkpoint(name, tmp_path):
    sessions = _random_sessions(0)
    write_dataset(tmp_path / "d", sessions, 0, "test")
    n = Normaliser.fit(sessions[:1])
    torch.manual_seed(0)
    m = build_model(name, 32, 128).eval()
    record = {"split": {"train": ["u0/0"], "val": ["u0/1"], "test": ["u0/2"]}}
    save_checkpoint(tmp_path / "ck", Checkpoint(m, name, 32, 128, n, record=record))
    r = evaluate_checkpoint(tmp_path / "ck", tmp_path / "d")
    assert r["sessions"] == ["u0/2"] and r["n_windows"] == 300 - 127
    for key in (
        "elbow_rmse_mm",
        "wrist_rmse_mm",
        "elbow_std_mm",
        "wrist_std_mm",
        "elbow_p90_mm",
        "wrist_y_rmse_mm",
        "windows_per_s",
        "inference_ms_per_window",
    ):
        assert np.isfinite(r[key]) and r[key] > 0, key
    # The numbers are those of the eager model on the same windows.
    x = torch.from_numpy(
        n.counts(
            np.stack([sessions[2].counts[e - 127 : e + 1] for e in range(127, 300)]).astype(float)
        )
    )
    with torch.no_grad():
        pred = n.pose_m(m(x).numpy())
    true = np.c_[sessions[2].elbow_rel_shoulder_m, sessions[2].wrist_rel_shoulder_m][127:]
    assert r["elbow_rmse_mm"] == pytest.approx(pose_metrics(pred, true)["elbow_rmse_mm"], rel=1e-4)
    assert evaluate_checkpoint(tmp_path / "ck", tmp_path / "d", "all")["n_windows"] == 3 * 173
    write_dataset(tmp_path / "other", [sessions[0]], 0, "test")
    with pytest.raises(DatasetError, match="use --split all"):
        evaluate_checkpoint(tmp_path / "ck", tmp_path / "other")


def test_forked_workers_give_the_same_predictions():
    """The fast path over 2 forked workers returns what one process returns, in order."""
    from twin.data.windows import TEST_STRIDE, WindowSet
    from twin.estimation.evaluate import predict_windows

    rng = np.random.default_rng(1)
    sessions = [
        SessionArrays(
            np.arange(700) / 100.0,
            rng.integers(300, 700, (700, 32)),
            rng.normal(size=(700, 3)) * 0.05,
            rng.normal(size=(700, 3)) * 0.1,
            {"user": "u0", "session_index": i},
        )
        for i in range(2)
    ]
    n = Normaliser.fit(sessions)
    torch.manual_seed(0)
    ck = Checkpoint(build_model("transformer", 32, 128).eval(), "transformer", 32, 128, n)
    windows = WindowSet(sessions, n, 128, TEST_STRIDE, None)
    one = predict_windows(ck, windows, batch_size=64)
    two = predict_windows(ck, windows, batch_size=64, workers=2)
    assert len(one[0]) == len(windows) == 2 * (700 - 127)
    np.testing.assert_array_equal(one[0], two[0])
    np.testing.assert_array_equal(one[1], two[1])


def test_checkpoints_compared_on_the_same_windows(tmp_path):
    sessions = _random_sessions(1)
    write_dataset(tmp_path / "d", sessions, 0, "test")
    n = Normaliser.fit(sessions[:1])
    split = {"train": ["u0/0"], "val": ["u0/1"], "test": ["u0/2"]}
    for name in ("transformer", "dlinear"):
        torch.manual_seed(0)
        m = build_model(name, 32, 128).eval()
        save_checkpoint(tmp_path / name, Checkpoint(m, name, 32, 128, n, record={"split": split}))
    specs = [str(tmp_path / "transformer"), str(tmp_path / "dlinear")]
    keys, windows, true, preds = predict_checkpoints(specs, tmp_path / "d", "test")
    assert keys == ["u0/2"] and len(windows) == len(true) == 300 - 127 and len(preds) == 2
    for spec, pred in zip(specs, preds, strict=True):
        alone, alone_true, _ = predict_windows(load_checkpoint(spec), windows)
        np.testing.assert_array_equal(pred, alone)
        np.testing.assert_array_equal(true, alone_true)
    # Another split reads other windows: refused, naming the checkpoint.
    other = {"train": ["u0/0"], "val": ["u0/2"], "test": ["u0/1"]}
    m = build_model("dlinear", 32, 128).eval()
    save_checkpoint(
        tmp_path / "other", Checkpoint(m, "dlinear", 32, 128, n, record={"split": other})
    )
    with pytest.raises(DatasetError, match=r"other.*reads other windows"):
        predict_checkpoints([specs[0], str(tmp_path / "other")], tmp_path / "d", "test")
