"""``twin view`` without a display, and ``twin trials review`` on a batch folder."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from twin.cli import app
from twin.errors import TwinError
from twin.record.cli import has_display

runner = CliRunner()


def test_view_without_display_says_how(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "trial.rrd"
    rrd.write_bytes(b"placeholder: not opened without a display")
    assert not has_display()
    result = runner.invoke(app, ["view", str(rrd)])
    assert result.exit_code == 0, result.output
    assert f"rerun --serve-web --bind 127.0.0.1 {rrd}" in result.output
    assert "http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy" in (
        result.output
    )


def test_view_missing_file_is_a_clear_error(tmp_path):
    result = runner.invoke(app, ["view", str(tmp_path / "nope.rrd")])
    assert isinstance(result.exception, TwinError)
    assert "nope.rrd: no such recording" in str(result.exception)


def _summary(trial_id: str, outcome: str, distance: float, recording: str | None) -> dict:
    return {
        "trial_id": trial_id,
        "outcome": outcome,
        "description": f"trial {trial_id}",
        "min_true_distance_mm": distance,
        "recording": recording,
    }


@pytest.mark.parametrize("recorded", [True, False])
def test_trials_review_orders_by_outcome(tmp_path, recorded):
    (tmp_path / "trials").mkdir()
    (tmp_path / "recordings").mkdir()
    rows = [
        ("natural-ssm-0000", "success", 300.0),
        ("natural-ssm-0001", "missed_stop", 40.0),
        ("natural-ssm-0002", "unnecessary_stop", 250.0),
        ("natural-ssm-0003", "missed_stop", -5.0),
    ]
    for trial_id, outcome, dist in rows:
        rec = f"recordings/{trial_id}.rrd" if recorded else None
        if recorded:
            (tmp_path / rec).write_bytes(b"rrd")
        s = _summary(trial_id, outcome, dist, rec)
        (tmp_path / "trials" / f"{trial_id}.json").write_text(json.dumps(s))
    result = runner.invoke(app, ["trials", "review", str(tmp_path)])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    order = [line.split()[1] for line in lines[:4]]
    # Misses first, the closest (deepest) miss first; then unnecessary stops; then successes.
    assert order == ["natural-ssm-0003", "natural-ssm-0001", "natural-ssm-0002", "natural-ssm-0000"]
    if recorded:
        assert lines[0].endswith(f"twin view {tmp_path}/recordings/natural-ssm-0003.rrd")
    else:
        assert lines[0].endswith("not recorded (run with --rerun)")
    table = [r for r in (tmp_path / "review.md").read_text().splitlines() if r.startswith("| ")]
    assert [r.split(" | ")[1] for r in table[1:]] == order
