"""Batches: deterministic seeds, resumable runs, Table IV report."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from twin.cli import app
from twin.errors import TwinError
from twin.hri.batch import (
    BatchSpec,
    estimator_driven_first,
    run_batch,
    trial_path,
    trial_seed,
)


def test_trial_seed_depends_on_scenario_and_index_not_policy():
    assert trial_seed(0, "blocking", 3) == trial_seed(0, "blocking", 3)
    assert trial_seed(0, "blocking", 3) != trial_seed(0, "blocking", 4)
    assert trial_seed(0, "blocking", 3) != trial_seed(0, "natural", 3)
    assert (
        BatchSpec("natural", 2, "oracle", 5).configs()[1].seed
        == BatchSpec("natural", 2, "none", 5).configs()[1].seed
    )


def test_estimator_driven_trials_are_started_first_each_group_in_order():
    specs = [BatchSpec("blocking", 2, p, 0) for p in ("oracle", "pause_resume", "none", "ssm")]
    jobs = [(c, s) for s in specs for c in s.configs()]
    order = [c.trial_id for c, _ in estimator_driven_first(jobs)]
    assert order == [
        "blocking-pause_resume-0000",
        "blocking-pause_resume-0001",
        "blocking-ssm-0000",
        "blocking-ssm-0001",
        "blocking-oracle-0000",
        "blocking-oracle-0001",
        "blocking-none-0000",
        "blocking-none-0001",
    ]


def test_interrupted_batch_resumes_without_redoing(tmp_path):
    first = BatchSpec("blocking", 2, "none", 7)
    run_batch(first, tmp_path, workers=1)
    done = {c.trial_id: trial_path(tmp_path, c).stat().st_mtime_ns for c in first.configs()}
    # The "interrupted" run: a half-written third trial file left behind.
    more = BatchSpec("blocking", 3, "none", 7)
    broken = trial_path(tmp_path, more.configs()[2])
    broken.write_text('{"trial_id": "blocking-none-0002", "seed":')
    summaries = run_batch(more, tmp_path, workers=1)
    assert [s["index"] for s in summaries] == [0, 1, 2]
    for c in first.configs():
        assert trial_path(tmp_path, c).stat().st_mtime_ns == done[c.trial_id]
    assert json.loads(broken.read_text())["outcome"] == "missed_stop"
    assert len(list((tmp_path / "trials").glob("*.json"))) == 3


def test_report_json_has_table_iv_fields(tmp_path):
    run_batch(BatchSpec("natural", 1, "none", 1), tmp_path, workers=1)
    result = CliRunner().invoke(app, ["trials", "report", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)["rows"]
    for key in ("trials", "stop_needed", "success", "missed_stop", "unnecessary_stop", "contacts"):
        assert key in rows[0]
    assert (tmp_path / "report.md").read_text().startswith("| scenario")


def test_report_pools_the_trials_estimate_errors():
    from twin.hri.report import markdown, table

    base = {"scenario": "natural", "policy": "pause_resume", "stop_needed": True, "contacts": 0}
    base |= {"outcome": "success", "time_paused_s": 1.0, "min_true_distance_mm": 40.0}
    trials = [
        base | {"elbow_estimate_rmse_mm": 30.0, "wrist_estimate_rmse_mm": 60.0},
        base | {"elbow_estimate_rmse_mm": 40.0, "wrist_estimate_rmse_mm": 80.0},
        base,  # a summary from before the field: left out, not counted as 0
    ]
    (row,) = table(trials)
    assert row["elbow_estimate_rmse_mm"] == round(np.sqrt((30.0**2 + 40.0**2) / 2), 1)
    assert row["wrist_estimate_rmse_mm"] == round(np.sqrt((60.0**2 + 80.0**2) / 2), 1)
    assert row["wrist_estimate_rmse_near_mm"] is None
    assert "| 35 / 71 |  |" in markdown([row])


def test_report_counts_short_and_touching_missed_stops():
    from twin.hri.report import SHORT_MISS_TICKS, table

    base = {"scenario": "blocking", "policy": "pause_resume", "stop_needed": True}
    base |= {"time_paused_s": 0.0, "min_true_distance_mm": 10.0, "outcome": "missed_stop"}
    trials = [
        base | {"missed_ticks": SHORT_MISS_TICKS - 1, "contacts": 0},
        base | {"missed_ticks": SHORT_MISS_TICKS, "contacts": 3},
        base | {"outcome": "success", "missed_ticks": 0, "contacts": 5},  # stopped, touched
    ]
    (row,) = table(trials)
    assert (row["missed_stop"], row["missed_stops_short"], row["missed_stops_with_contact"]) == (
        2,
        1,
        1,
    )


def test_unknown_scenario_is_refused_before_any_worker_starts():
    with pytest.raises(TwinError, match="unknown scenario 'blocked'"):
        BatchSpec("blocked", 2, "oracle", 0)


def test_policy_is_checked_before_anything_is_written(tmp_path):
    outside = tmp_path / "victim.json"
    outside.write_text('{"keep": true}')
    out = tmp_path / "batch"
    for bad in ("../../victim", "../victim", "nope"):
        with pytest.raises(TwinError, match="unknown policy"):
            run_batch(BatchSpec("blocking", 1, bad, 0), out, workers=1)
    assert outside.read_text() == '{"keep": true}' and not out.exists()
    with pytest.raises(TwinError, match="--trials: expected an integer >= 1"):
        BatchSpec("blocking", 0, "none", 0)
    with pytest.raises(TwinError, match="--seed: a seed is an integer"):
        BatchSpec("blocking", 1, "none", -1)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"checkpoint": "other"}, "checkpoint"),
        ({"rerun": True}, "rerun"),
        ({"trials": 1}, "trials"),
        ({"seed": 8}, "seed"),
    ],
)
def test_resume_with_other_settings_is_refused_and_metadata_kept(tmp_path, change, key):
    from twin.hri.batch import _batch_meta

    spec = BatchSpec("blocking", 2, "none", 7)
    meta_path = tmp_path / "batch-blocking-none.json"
    meta_path.write_text(json.dumps(_batch_meta(spec)))
    before = meta_path.read_text()
    other = BatchSpec(**{**spec.__dict__, **change})
    with pytest.raises(TwinError, match=rf"written for {key} "):
        run_batch(other, tmp_path, workers=1, recorder=lambda *a: "x.rrd")
    assert meta_path.read_text() == before


def test_junk_batch_file_is_a_clear_error(tmp_path):
    (tmp_path / "batch-blocking-none.json").write_bytes(b"\xff\xfe junk")
    with pytest.raises(TwinError, match="not a batch file"):
        run_batch(BatchSpec("blocking", 1, "none", 0), tmp_path, workers=1)
    (tmp_path / "batch-blocking-none.json").write_text("[1, 2]")
    with pytest.raises(TwinError, match="not a batch file"):
        run_batch(BatchSpec("blocking", 1, "none", 0), tmp_path, workers=1)
    (tmp_path / "trials").mkdir(exist_ok=True)
    (tmp_path / "trials" / "x.json").write_text('"a string"')
    from twin.hri.batch import load_trials

    with pytest.raises(TwinError, match="not a trial summary"):
        load_trials(tmp_path)


def test_missing_menagerie_is_one_error_before_the_pool(tmp_path, monkeypatch):
    from twin.errors import ModelResolutionError

    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path / "no-menagerie"))
    with pytest.raises(ModelResolutionError, match="MENAGERIE_ROOT"):
        run_batch(BatchSpec("blocking", 1, "none", 0), tmp_path / "b", workers=2)


def test_a_folder_of_recordings_becomes_the_mocap_trials(tmp_path):
    """``--mocap DIR``: any folder of recordings (at any depth); trial i plays take i mod n,
    and the batch's metadata lists the takes in trial order."""
    import shutil

    src = Path(__file__).parent / "data" / "mocap" / "hri_animations"
    clips = tmp_path / "my_recordings" / "nested"
    clips.mkdir(parents=True)
    for name in ("PickPlaceCloseHuman/1.csv", "HumanRobotHandover/0.csv"):
        shutil.copy(src / name, clips / name.replace("/", "_"))
    spec = BatchSpec("mocap", 3, "oracle", 0, mocap_dir=str(tmp_path / "my_recordings"))
    takes = sorted(str(p) for p in clips.iterdir())
    assert spec.takes() == [takes[0], takes[1], takes[0]]
    rows = sorted(run_batch(spec, tmp_path / "out", workers=1), key=lambda r: r["index"])
    assert [Path(takes[i % 2]).name in r["description"] for i, r in enumerate(rows)] == [True] * 3
    meta = json.loads((tmp_path / "out" / "batch-mocap-oracle.json").read_text())
    assert meta["takes"] == spec.takes() and meta["mocap_dir"] == spec.mocap_dir
    with pytest.raises(TwinError, match="for --scenario mocap"):
        BatchSpec("blocking", 1, "oracle", 0, mocap_dir=str(tmp_path))
    (tmp_path / "empty").mkdir()
    with pytest.raises(TwinError, match="no MoCap recordings"):
        BatchSpec("mocap", 1, "oracle", 0, mocap_dir=str(tmp_path / "empty"))
