"""Ensembles: the members' mean through the eager model, the fast path, the stream and
evaluation; folders written whole; members that do not fit, refused by name."""

import json

import numpy as np
import pytest
import torch

from twin.data.normalise import Normaliser
from twin.errors import CheckpointError
from twin.estimation.checkpoint import (
    Checkpoint,
    load_checkpoint,
    make_ensemble,
    predict_m,
    save_checkpoint,
)
from twin.estimation.ensemble import ENSEMBLE_FILE, EnsembleModel
from twin.estimation.evaluate import predict_windows
from twin.estimation.fast import FastEnsemble, fast_path
from twin.estimation.registry import build_model
from twin.estimation.streaming import StreamingEstimator

torch.set_num_threads(1)
H = 128


def _normaliser(seed: int = 0) -> Normaliser:
    rng = np.random.default_rng(seed)
    return Normaliser(
        rng.uniform(300, 600, 32), rng.uniform(30, 90, 32), rng.normal(size=6) * 0.1,
        np.full(6, 0.05), 1,
    )  # fmt: skip


def _member(tmp_path, name, params, seed, normaliser=None):
    """A saved member trained (so its record says) on session a, tested on b."""
    torch.manual_seed(seed)
    model = build_model(name, 32, H, params).eval()
    record = {
        "split": {"train": ["a"], "val": [], "test": ["b"]},
        "data": {"sessions_sha256": {"a": "sha-a"}},
    }
    uncertainty = {"elbow": 0.04 + seed * 0.01, "wrist": 0.07}
    ck = Checkpoint(model, name, 32, H, normaliser or _normaliser(), uncertainty, record)
    return save_checkpoint(tmp_path / f"{name}{seed}", ck, "# card\n")


@pytest.fixture
def members(tmp_path):
    """A batch-norm, flattened TST and a layer-norm, pooled one: the shipped kinds."""
    return [
        _member(tmp_path, "transformer", {}, 0),
        _member(tmp_path, "transformer", {"norm": "layer", "readout": "mean"}, 1),
    ]


def _frames(n, seed=2):
    rng = np.random.default_rng(seed)
    return np.clip(_normaliser().counts_mean + 40 * rng.normal(size=(n, 32)), 0, 1023)


def test_the_ensemble_is_the_members_mean(tmp_path, members):
    ens = make_ensemble(tmp_path / "ens", members)
    assert ens.name == "ensemble" and isinstance(ens.model, EnsembleModel)
    parts = [load_checkpoint(m) for m in members]
    x = torch.randn(3, H, 32)
    want = torch.stack([predict_m(p, x) for p in parts]).mean(0)
    # The members average in float32 before the pose is scaled to metres: 1e-9 m apart.
    torch.testing.assert_close(predict_m(ens, x), want, rtol=0, atol=1e-8)
    # The record lets --split test and twin calibrate work as for one model.
    assert ens.record["split"] == parts[0].record["split"]
    assert ens.record["data"]["sessions_sha256"] == {"a": "sha-a"}
    assert ens.uncertainty_m == {"elbow": 0.05, "wrist": 0.07}  # the larger member's
    card = (tmp_path / "ens" / "model_card.md").read_text()
    assert all(str(m) in card for m in members)


def test_fast_path_and_stream_agree_with_the_eager_mean(tmp_path, members):
    ens = make_ensemble(tmp_path / "ens", members)
    fast = fast_path(ens.model, ens.normaliser)
    assert isinstance(fast, FastEnsemble) and len(fast.members) == 2
    frames = _frames(140)
    windows = np.stack([frames[i : i + H] for i in range(13)])
    x = torch.from_numpy(ens.normaliser.counts(windows))
    eager = predict_m(ens, x).numpy()
    np.testing.assert_allclose(fast.forward_batch(windows), eager, atol=2e-6)
    for use_fast in (True, False):
        est = StreamingEstimator(ens, fast=use_fast)
        outs = [est.update(f) for f in frames]
        assert all(o is None for o in outs[: H - 1])
        got = np.array(
            [np.r_[o.elbow_rel_shoulder_m, o.wrist_rel_shoulder_m] for o in outs[H - 1 :]]
        )
        np.testing.assert_allclose(got, eager, atol=2e-6)


def test_evaluation_runs_the_fast_path_forked_or_not(tmp_path, members):
    from twin.data.session import SessionArrays
    from twin.data.windows import WindowSet

    ens = make_ensemble(tmp_path / "ens", members)
    n = 2 * 512 + H
    counts = _frames(n).astype(np.uint16)
    pose = np.zeros((n, 3))
    ws = WindowSet([SessionArrays(np.arange(n) / 100.0, counts, pose, pose, {})],
                   ens.normaliser, H, 1, None)  # fmt: skip
    eager, _, _ = predict_windows(ens, ws, fast=False)
    one, _, _ = predict_windows(ens, ws)
    two, _, _ = predict_windows(ens, ws, workers=2)
    np.testing.assert_allclose(one, eager, atol=2e-6)
    np.testing.assert_array_equal(one, two)


def test_a_failed_ensemble_leaves_nothing_and_names_the_member(tmp_path):
    a = _member(tmp_path, "transformer", {}, 0)
    b = _member(tmp_path, "transformer", {}, 1, normaliser=_normaliser(5))
    with pytest.raises(CheckpointError, match="another normaliser"):
        make_ensemble(tmp_path / "ens", [a, b])
    assert not (tmp_path / "ens").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".ens")]
    with pytest.raises(CheckpointError, match="not empty"):
        make_ensemble(a, [a, a])


def test_bad_ensemble_files_are_refused_by_name(tmp_path, members):
    folder = tmp_path / "ens"
    make_ensemble(folder, members)
    doc = json.loads((folder / ENSEMBLE_FILE).read_text())
    for edit, message in (
        ({"members": doc["members"][:1]}, "1 members"),
        ({"members": [*doc["members"][:1], "../../elsewhere"]}, "not a folder inside"),
        ({"ensemble_version": 2}, "ensemble_version 2"),
    ):
        (folder / ENSEMBLE_FILE).write_text(json.dumps({**doc, **edit}))
        with pytest.raises(CheckpointError, match=message):
            load_checkpoint(folder)
    (folder / ENSEMBLE_FILE).write_text("{")
    with pytest.raises(CheckpointError, match="not an ensemble"):
        load_checkpoint(folder)


def test_non_tst_members_run_eagerly(tmp_path):
    a, b = _member(tmp_path, "cnn1d", {}, 0), _member(tmp_path, "fcnn", {}, 1)
    ens = make_ensemble(tmp_path / "ens", [a, b])
    assert fast_path(ens.model, ens.normaliser) is None
    est = StreamingEstimator(ens)
    outs = [est.update(f) for f in _frames(H)]
    assert outs[-1] is not None and np.isfinite(outs[-1].wrist_rel_shoulder_m).all()


def test_the_command_writes_an_ensemble_that_evaluate_reads(tmp_path, members):
    from typer.testing import CliRunner

    from twin.cli import app

    out = tmp_path / "ens"
    args = ["ensemble", "--member", str(members[0]), "--member", str(members[1]), "--out", str(out)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "ensemble of 2 members" in result.output
    assert load_checkpoint(out).name == "ensemble"
    again = CliRunner().invoke(app, args)
    assert again.exit_code != 0 and "not empty" in str(again.exception or again.output)
    as_json = CliRunner().invoke(app, [*args[:-1], str(tmp_path / "ens2"), "--json"])
    assert as_json.exit_code == 0, as_json.output
    report = json.loads(as_json.output)
    assert report["sources"] == [str(m) for m in members] and len(report["members"]) == 2


def test_an_ensemble_is_not_saved_as_one_model(tmp_path, members):
    ens = make_ensemble(tmp_path / "ens", members)
    with pytest.raises(CheckpointError, match="make_ensemble"):
        save_checkpoint(tmp_path / "flat", ens)
    assert not (tmp_path / "flat").exists()
