"""ArmTrajectory: labels, segment lengths, resampling, plausibility."""

import numpy as np
import pytest

from twin.errors import InputFormatError
from twin.mocap.trajectory import ArmTrajectory, check_plausible


def _traj(rate_hz=120.0, n=240):
    t = np.arange(n) / rate_hz
    s = np.tile([0.0, -0.17, 0.36], (n, 1))
    e = s + np.stack([0.29 * np.sin(t), 0 * t, -0.29 * np.cos(t)], axis=1)
    w = e + np.array([0.25, 0.0, 0.0])
    return ArmTrajectory(t, s, e, w, source={"file": "x"})


def test_labels_and_lengths():
    tr = _traj()
    np.testing.assert_allclose(tr.elbow_rel_shoulder_m, tr.elbow_m - tr.shoulder_m)
    np.testing.assert_allclose(tr.wrist_rel_shoulder_m[:, 0], 0.29 * np.sin(tr.t_s) + 0.25)
    assert tr.segment_lengths_m() == pytest.approx({"upper_arm": 0.29, "forearm": 0.25})
    assert tr.fps == pytest.approx(120.0)


def test_resample_to_100_hz():
    tr = _traj(rate_hz=120.0, n=241)  # 2.0 s
    r = tr.resample(100.0)
    assert len(r) == 201 and r.fps == pytest.approx(100.0)
    np.testing.assert_allclose(r.elbow_m[:, 0], 0.29 * np.sin(r.t_s), atol=1e-4)
    assert r.source["resampled_hz"] == 100.0 and r.source["file"] == "x"


def test_shape_and_time_checks():
    tr = _traj()
    with pytest.raises(ValueError, match="elbow_m must have shape"):
        ArmTrajectory(tr.t_s, tr.shoulder_m, tr.elbow_m[:-1], tr.wrist_m)
    with pytest.raises(ValueError, match="strictly increasing"):
        ArmTrajectory(tr.t_s[::-1], tr.shoulder_m, tr.elbow_m, tr.wrist_m)


def test_implausible_lengths_name_the_frame():
    tr = _traj()
    short = ArmTrajectory(tr.t_s, tr.shoulder_m, tr.shoulder_m + 0.0001, tr.wrist_m)
    with pytest.raises(
        InputFormatError, match=r"f\.csv: frame 0: upper arm length .*metres read as millimetres"
    ):
        check_plausible(short, "f.csv")
