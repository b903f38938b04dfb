"""``twin fmg simulate / plot / report`` through the real CLI."""

import json

import numpy as np
from typer.testing import CliRunner

from twin.body.motion import save_motion_npz
from twin.cli import app
from twin.mocap.synthetic import generate_motion

runner = CliRunner()


def test_simulate_synthetic_writes_counts_labels_and_seed(tmp_path):
    out = tmp_path / "s.npz"
    res = runner.invoke(
        app,
        [
            "fmg",
            "simulate",
            "--motion",
            "synthetic:hold",
            "--seconds",
            "2",
            "--session",
            "3",
            "--seed",
            "5",
            "--out",
            str(out),
        ],
    )
    assert res.exit_code == 0, res.output
    with np.load(out, allow_pickle=False) as z:
        assert z["counts"].shape == (200, 32) and z["counts"].dtype == np.uint16
        assert z["t"].shape == (200,) and np.all(np.diff(z["t"]) > 0)
        assert z["elbow_rel_shoulder_m"].shape == (200, 3)
        assert z["wrist_rel_shoulder_m"].shape == (200, 3)
        assert int(z["seed"]) == 5 and int(z["session"]) == 3
        meta = json.loads(str(z["meta_json"]))
    assert meta["donning"]["seed"] == 5 and meta["motion"]["kind"] == "hold"
    assert not list(tmp_path.glob(".*"))  # atomic write left no temp file

    png = tmp_path / "s.png"
    res = runner.invoke(app, ["fmg", "plot", str(out), "--out", str(png)])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_from_a_motion_file(tmp_path):
    motion = save_motion_npz(tmp_path / "m.npz", generate_motion("flex", 1.5, 2))
    out = tmp_path / "f.npz"
    res = runner.invoke(
        app, ["fmg", "simulate", "--motion", str(motion), "--seconds", "1", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    with np.load(out, allow_pickle=False) as z:
        assert len(z["t"]) == 101


def test_bad_inputs_are_named(tmp_path):
    res = runner.invoke(
        app, ["fmg", "simulate", "--motion", str(tmp_path / "none.npz"), "--out", "x.npz"]
    )
    assert res.exit_code != 0 and "none.npz" in str(res.exception)
    bad = tmp_path / "bad.npz"
    np.savez(bad, t=np.zeros(3))
    res = runner.invoke(app, ["fmg", "plot", str(bad), "--out", str(tmp_path / "p.png")])
    assert "missing keys" in str(res.exception)


def test_report_writes_ranges_and_sensitivities(tmp_path):
    res = runner.invoke(app, ["fmg", "report", "--out", str(tmp_path), "--seconds", "5"])
    assert res.exit_code == 0, res.output
    rep = json.loads((tmp_path / "report.json").read_text())
    assert len(rep["channels"]) == 32
    assert rep["summary"]["all_counts_within_0_1023"]
    assert rep["summary"]["median_abs_co_contraction_delta_counts"] > 1
    assert rep["summary"]["median_donning_sd_counts"] > 1
    assert (tmp_path / "report.md").read_text().startswith("# FMG device report")
    # The donning spec is printed and recorded.
    assert "donning spec" in res.output and "button_seat_depth_m" in res.output
    assert {v["name"] for v in rep["donning_spec"]} >= {"harness_tension", "band_rotation_rad"}
    assert (tmp_path / "counts.png").stat().st_size > 1000


def _simulate(tmp_path, name, *extra):
    out = tmp_path / name
    res = runner.invoke(
        app,
        [
            "fmg",
            "simulate",
            "--motion",
            "synthetic:hold",
            "--seconds",
            "1",
            "--session",
            "4",
            "--seed",
            "2",
            "--out",
            str(out),
            *extra,
        ],
    )
    return res, out


def test_simulate_replays_a_recorded_donning(tmp_path):
    res, first = _simulate(tmp_path, "a.npz")
    assert res.exit_code == 0, res.output
    with np.load(first, allow_pickle=False) as z:
        meta = json.loads(str(z["meta_json"]))
        counts = z["counts"].copy()
    record = tmp_path / "donning.json"
    record.write_text(json.dumps(meta["donning"]))
    # Same session and seed with the donning replayed from its record: the same counts.
    res, again = _simulate(tmp_path, "b.npz", "--donning", str(record))
    assert res.exit_code == 0, res.output
    with np.load(again, allow_pickle=False) as z:
        np.testing.assert_array_equal(z["counts"], counts)
        assert json.loads(str(z["meta_json"]))["donning_replayed_from"] == str(record)
    # The meta of a run (holding a donning record) works as well.
    run_meta = tmp_path / "meta.json"
    run_meta.write_text(json.dumps(meta))
    res, _ = _simulate(tmp_path, "c.npz", "--donning", str(run_meta))
    assert res.exit_code == 0, res.output


def test_a_bad_donning_record_is_a_one_line_error(tmp_path):
    res, first = _simulate(tmp_path, "a.npz")
    with np.load(first, allow_pickle=False) as z:
        rec = json.loads(str(z["meta_json"]))["donning"]
    rec["values"]["harness_tension"] = 3.0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(rec))
    res, _ = _simulate(tmp_path, "b.npz", "--donning", str(bad))
    # (twin.cli.main maps the InputFormatError to "error: ..." and exit code 2.)
    assert res.exit_code != 0
    assert "bad.json" in str(res.exception) and "harness_tension" in str(res.exception)
