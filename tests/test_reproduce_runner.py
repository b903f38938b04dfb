"""`twin reproduce all --scale tiny`: every experiment writes its Markdown, JSON and PNG, and
the tables are sane (finite, in the order the code claims, consistent with each other).

This is the CI smoke test of the reproductions (about a minute on one core); the small and
paper scales run the same code with more data, epochs and repetitions.
"""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from twin.cli import app
from twin.errors import TwinError
from twin.paths import CHECKPOINTS_DIR
from twin.reproduce.context import TRANSFORMER_MODEL, check_finite
from twin.reproduce.runner import EXPERIMENTS, experiment_names, reproduce
from twin.reproduce.scale import SCALES, THRESHOLDS_PCT

SEED = 3


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("reproduce")
    result = CliRunner().invoke(
        app, ["reproduce", "all", "--out", str(d), "--scale", "tiny", "--seed", str(SEED)]
    )
    assert result.exit_code == 0, result.output
    return d


def _json(out, name):
    return json.loads((out / f"{name}.json").read_text())


def _finite(*xs):
    return all(x is not None and math.isfinite(x) for x in xs)


def test_every_experiment_writes_md_json_png_with_seed_scale_and_versions(out):
    for name in EXPERIMENTS:
        d = _json(out, name)
        assert d["experiment"] == name and d["seed"] == SEED
        assert d["scale"] == json.loads(json.dumps(SCALES["tiny"].to_dict()))
        assert {"numpy", "torch", "mujoco", "fmg-twin"} <= set(d["versions"])
        assert d["figures"] and all((out / f).stat().st_size > 10_000 for f in d["figures"])
        md = (out / f"{name}.md").read_text()
        assert "Scale `tiny`" in md and f"seed {SEED}" in md and "|" in md
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temp files


def test_model_table_rows_in_the_papers_order_and_finite(out):
    rows = _json(out, "table-models")["results"]["rows"]
    names = [r["model"] for r in rows]
    assert names[:5] == ["fcnn", "cnn1d", "dlinear", "cnn_lstm", "transformer"]
    for r in rows:
        assert _finite(r["elbow_rmse_mm"], r["wrist_rmse_mm"], r["inference_ms"])
        # The error's spread over windows: a trained model's errors are never all equal.
        assert r["elbow_rmse_mm"] > 0 and r["wrist_std_mm"] > 0 and r["inference_ms"] > 0
    assert rows[4]["paper"]["wrist_rmse_mm"] == 120 and rows[5]["paper"] is None
    assert _finite(rows[4]["fast_inference_ms"])
    for r in rows:  # the table's figure is the mean over the seeds' runs
        assert len(r["seeds"]) == SCALES["tiny"].model_seeds
        assert r["wrist_rmse_mm"] == np.mean([s["wrist_rmse_mm"] for s in r["seeds"]])


def test_importance_is_ranked_and_matches_its_scores(out):
    r = _json(out, "importance")["results"]
    score = np.array(r["score_pct"])
    assert score.shape == (32,) and np.isfinite(score).all()
    np.testing.assert_allclose(score, (np.array(r["elbow_pct"]) + r["wrist_pct"]) / 2)
    assert sorted(r["ranking"]) == list(range(1, 33))
    ranked = np.array(r["ranked_scores_pct"])
    assert (np.diff(ranked) <= 0).all()
    np.testing.assert_allclose(ranked, score[np.array(r["ranking"]) - 1])
    assert r["paper_ranking"][0] == 32 and -1 <= r["spearman_vs_paper"] <= 1
    shares = r["section_share_pct"]
    assert list(shares) == ["harness_back", "shoulder_strap", "arm_band"]
    assert sum(shares.values()) == pytest.approx(100.0)
    assert r["paper_section_share_pct"]["arm_band"] == pytest.approx(15.4, abs=0.05)


def test_sensor_reduction_keeps_fewer_sensors_as_the_threshold_rises(out):
    d = _json(out, "sensor-reduction")["results"]
    rows = d["rows"]
    score = np.array(_json(out, "importance")["results"]["score_pct"])
    assert rows[0]["threshold_pct"] is None and rows[0]["sensors_retained"] == 32
    assert [r["threshold_pct"] for r in rows[1:]] == list(THRESHOLDS_PCT)
    kept = [r["sensors_retained"] for r in rows]
    assert (np.diff(kept) <= 0).all()
    for r in rows[1:]:
        assert r["sensors"] == [i + 1 for i in np.flatnonzero(score >= r["threshold_pct"])]
        trained = r["sensors_retained"] > 0
        assert _finite(r["wrist_rmse_mm"], r["elbow_rmse_mm"]) == trained
        assert len(r["seeds"]) == (SCALES["tiny"].model_seeds if trained else 0)
        if trained:
            mean = np.mean([t["wrist_rmse_mm"] for t in r["seeds"]])
            assert r["wrist_rmse_mm"] == pytest.approx(mean)
    assert set(d["monotone_within_seed_sd"]) == {"wrist", "elbow"}


def test_sessions_curve_has_every_k_and_draw(out):
    d = _json(out, "sessions")["results"]
    scale = SCALES["tiny"]
    ks = [s["K"] for s in d["summary"]]
    assert ks == sorted(ks) == list(scale.session_counts)
    assert len(d["runs"]) == len(ks) * scale.session_draws
    for run in d["runs"]:
        assert len(run["sessions"]) == run["K"] == len(set(run["sessions"]))
        assert _finite(run["elbow_rmse_mm"], run["wrist_rmse_mm"])
    for s in d["summary"]:
        assert s["draws"] == scale.session_draws
        runs = [r["wrist_rmse_mm"] for r in d["runs"] if r["K"] == s["K"]]
        assert s["wrist_sd_mm"] == pytest.approx(np.std(runs))
        assert s["wrist_mean_mm"] == pytest.approx(np.mean(runs))


def test_transfer_users_differ_in_body_and_have_both_errors(out):
    rows = _json(out, "transfer")["results"]["rows"]
    assert [r["user"] for r in rows] == ["train", "user1", "user2", "user3"]
    assert [r["cc_cm"] for r in rows] == [98, 99, 92, 96]
    assert [r["uac_cm"] for r in rows] == [28, 30.5, 25.5, 34.5]
    scales = [r["arm_scale"] for r in rows]
    assert scales[0] == scales[2] == 1.0 and 1.0 < scales[1] < scales[3]
    assert rows[3]["upper_arm_m"] > rows[1]["upper_arm_m"] > rows[2]["upper_arm_m"]
    for r in rows[1:]:
        assert _finite(r["elbow_zs_mm"], r["wrist_zs_mm"], r["elbow_ft_mm"], r["wrist_ft_mm"])
        assert _finite(r["wrist_ft_lr1e3_mm"]) and len(r["ft_loss"]) == SCALES["tiny"].ft_epochs
        for joint in ("elbow", "wrist"):
            gap = r[f"{joint}_zs_mm"] - rows[0][f"{joint}_zs_mm"]
            if gap <= 0:
                assert r[f"{joint}_recovered"] is None
            else:
                share = (r[f"{joint}_zs_mm"] - r[f"{joint}_ft_mm"]) / gap
                assert r[f"{joint}_recovered"] == pytest.approx(share)
        assert set(r["ft_sessions"]).isdisjoint(r["test_sessions"])
        folds = r["folds"]
        assert len(folds) == SCALES["tiny"].transfer_folds
        assert folds[0]["test_sessions"] == r["test_sessions"]  # fold 0: the paper's split
        assert folds[0]["wrist_ft_mm"] == r["wrist_ft_mm"]
        tests = [f["test_sessions"][0] for f in folds]
        assert len(set(tests)) == len(tests)
        for f in folds:
            assert set(f["ft_sessions"]).isdisjoint(f["test_sessions"])
            assert set(f["ft_sessions"]) | set(f["test_sessions"]) == set(tests)
        for joint in ("elbow", "wrist"):
            zs = np.mean([f[f"{joint}_zs_mm"] for f in folds])
            assert r[f"{joint}_zs_folds_mm"] == pytest.approx(zs)
            gap = zs - rows[0][f"{joint}_zs_mm"]
            for ft in ("", "_heads"):
                ft_mm = r[f"{joint}_ft{ft}_folds_mm"]
                assert ft_mm == pytest.approx(np.mean([f[f"{joint}_ft{ft}_mm"] for f in folds]))
                expected = None if gap <= 0 else pytest.approx((zs - ft_mm) / gap)
                assert r[f"{joint}_recovered{ft}_folds"] == expected
        # The whole heads move more weights than the last layer: a different fit.
        assert all(f["wrist_ft_heads_mm"] != f["wrist_ft_mm"] for f in folds)


def test_hri_table_covers_both_scenarios(out):
    rows = _json(out, "hri")["results"]["rows"]
    assert {r["scenario"] for r in rows} == {"blocking", "natural"}
    for r in rows:
        total = r["success_rate"] + r["missed_stop_rate"] + r["unnecessary_stop_rate"]
        assert r["trials"] == SCALES["tiny"].hri_trials and total == pytest.approx(1.0)


def test_unknown_names_are_refused():
    assert experiment_names("all") == list(EXPERIMENTS)
    with pytest.raises(TwinError, match="unknown experiment"):
        experiment_names("table-5")
    result = CliRunner().invoke(app, ["reproduce", "hri", "--out", "x", "--scale", "huge"])
    assert result.exit_code != 0 and "huge" in str(result.exception)


def test_a_non_finite_result_is_an_error_naming_its_key():
    check_finite({"rows": [{"wrist_rmse_mm": 1.0}, {"wrist_rmse_mm": None}]}, "t")
    with pytest.raises(TwinError, match=r"t\.rows\[1\]\.wrist_rmse_mm is nan"):
        check_finite({"rows": [{"wrist_rmse_mm": 1.0}, {"wrist_rmse_mm": float("nan")}]}, "t")


def test_a_rerun_reuses_the_trained_model_and_gives_the_same_scores(out):
    weights = out / "_work" / f"tiny-seed{SEED}" / "ckpt" / "transformer" / "model.safetensors"
    before = weights.stat().st_mtime_ns
    first = _json(out, "importance")["results"]["score_pct"]
    (out / "_work" / f"tiny-seed{SEED}" / "ckpt" / "transformer" / "importance.json").unlink()
    done = reproduce("importance", out, "tiny", SEED, progress=False)
    assert weights.stat().st_mtime_ns == before
    assert done["importance"]["results"]["score_pct"] == first


def test_the_reproductions_train_the_shipped_defaults_transformer(out):
    """The Transformer of every experiment has the shipped default's read-out and norm; the
    baselines keep their own defaults (they have neither option)."""
    shipped = json.loads((CHECKPOINTS_DIR / "default" / "train_config.json").read_text())
    assert shipped["model"] == TRANSFORMER_MODEL
    ckpts = out / "_work" / f"tiny-seed{SEED}" / "ckpt"
    tst = json.loads((ckpts / "transformer" / "config.json").read_text())["params"]
    assert {k: tst[k] for k in TRANSFORMER_MODEL} == TRANSFORMER_MODEL
    for d in ckpts.iterdir():  # the seeds' and the sensor reduction's Transformers too
        if d.name.startswith(("transformer-seed", "reduced-")):
            params = json.loads((d / "config.json").read_text())["params"]
            assert {k: params[k] for k in TRANSFORMER_MODEL} == TRANSFORMER_MODEL, d.name
    assert "readout" not in json.loads((ckpts / "fcnn" / "config.json").read_text())["params"]
    config = _json(out, "table-models")["config"]
    assert config["transformer_model"] == TRANSFORMER_MODEL
    assert config["train_config"]["model"] == {}
