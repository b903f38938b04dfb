"""The normaliser: statistics, JSON round trip, constant channels, bad files."""

import numpy as np
import pytest

from twin.data.normalise import Normaliser
from twin.data.session import SessionArrays
from twin.errors import CheckpointError


def _session(offset: float, n: int = 500, seed: int = 0) -> SessionArrays:
    rng = np.random.default_rng(seed)
    counts = np.clip(rng.normal(400 + offset, 50, (n, 32)), 0, 1023).astype(int)
    counts[:, 5] = 300  # an FSR without contact
    return SessionArrays(
        np.arange(n) / 100.0, counts, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) + 1
    )


def test_fit_and_apply():
    sessions = [_session(0, seed=1), _session(100, seed=2)]
    n = Normaliser.fit(sessions)
    all_counts = np.concatenate([s.counts for s in sessions]).astype(float)
    np.testing.assert_allclose(n.counts_mean, all_counts.mean(0))
    assert n.counts_std[5] == 1.0  # constant channel keeps unit scale
    z = n.counts(all_counts)
    assert z.dtype == np.float32
    np.testing.assert_allclose(np.delete(z.std(0), 5), 1.0, rtol=1e-4)
    pose = np.concatenate([np.c_[s.elbow_rel_shoulder_m, s.wrist_rel_shoulder_m] for s in sessions])
    np.testing.assert_allclose(n.pose_m(n.pose(pose)), pose, atol=1e-6)
    assert n.n_samples == 1000


def test_json_round_trip_and_errors():
    n = Normaliser.fit([_session(0)])
    r = Normaliser.from_json(n.to_json())
    for f in ("counts_mean", "counts_std", "pose_mean_m", "pose_std_m"):
        np.testing.assert_array_equal(getattr(r, f), getattr(n, f))
    with pytest.raises(CheckpointError, match="not a normaliser JSON"):
        Normaliser.from_json("{}", source="x.json")
    bad = n.to_json().replace('"n_samples": 500', '"n_samples": 500, "x": 1')
    Normaliser.from_json(bad)  # extra keys are tolerated
    short = Normaliser(n.counts_mean[:31], n.counts_std[:31], n.pose_mean_m, n.pose_std_m, 1)
    with pytest.raises(CheckpointError, match="expected 32 channel"):
        Normaliser.from_json(short.to_json())
