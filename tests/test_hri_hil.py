"""`twin replay --policy pause_resume`: a trial policy on a recorded stream, deciding against
the twin's robot on its path (twin/hri/hil.py)."""

import json

from typer.testing import CliRunner

from twin.cli import app
from twin.hri.sensing import trial_frames
from twin.hri.trial import TrialConfig, TrialRunner
from twin.io import atomic_save_npz


def test_replay_runs_the_trial_policy_on_a_recorded_stream(tmp_path):
    runner = TrialRunner()
    motion, _ = runner.motion_for(TrialConfig("blocking", 0, 5, "pause_resume"))
    frames = trial_frames(motion, 5)
    n = 1200
    rec = tmp_path / "stream.npz"
    atomic_save_npz(rec, t=frames.t_s[:n], counts=frames.counts[:n])
    result = CliRunner().invoke(
        app,
        [
            "replay",
            "--file",
            str(rec),
            "--estimator",
            "default",
            "--policy",
            "pause_resume",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    stats = json.loads(result.stdout.strip().splitlines()[-1])
    assert stats["policy"] == "pause_resume"
    assert stats["frames_ok"] == n
    # One decision per valid frame; the first 127 wait for the estimator's window.
    assert sum(stats["decisions"].values()) >= n - 1
    assert stats["decisions"]["pause"] >= 127
