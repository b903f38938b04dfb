"""Batches: deterministic seeds, resumable runs, Table IV report."""

import json

import pytest
from typer.testing import CliRunner

from twin.cli import app
from twin.errors import TwinError
from twin.hri.batch import BatchSpec, run_batch, trial_path, trial_seed


def test_trial_seed_depends_on_scenario_and_index_not_policy():
    assert trial_seed(0, "blocking", 3) == trial_seed(0, "blocking", 3)
    assert trial_seed(0, "blocking", 3) != trial_seed(0, "blocking", 4)
    assert trial_seed(0, "blocking", 3) != trial_seed(0, "natural", 3)
    assert (
        BatchSpec("natural", 2, "oracle", 5).configs()[1].seed
        == BatchSpec("natural", 2, "none", 5).configs()[1].seed
    )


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


def test_unknown_scenario_is_refused_before_any_worker_starts():
    with pytest.raises(TwinError, match="unknown scenario 'blocked'"):
        BatchSpec("blocked", 2, "oracle", 0)
