"""Windows: never across sessions, labelled by their last sample, the right count."""

import numpy as np

from twin.data.normalise import Normaliser
from twin.data.session import SessionArrays
from twin.data.windows import WindowSet, window_index


def _sessions(lengths, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i, n in enumerate(lengths):
        counts = rng.integers(0, 1024, (n, 32))
        counts[:, 0] = i  # channel 0 tells the session apart
        counts[:, 1] = np.arange(n) % 1024  # channel 1 the sample index
        pose = np.column_stack([np.full(n, float(i)), np.arange(n, dtype=float)])
        out.append(
            SessionArrays(np.arange(n) / 100.0, counts, np.c_[pose, np.zeros(n)], np.zeros((n, 3)))
        )
    return out


def _identity_norm():
    return Normaliser(np.zeros(32), np.ones(32), np.zeros(6), np.ones(6), 0)


def test_no_window_crosses_a_session_boundary():
    lengths = [300, 128, 127, 517, 64 * 5 + 127]
    ws = WindowSet(_sessions(lengths), _identity_norm(), window=128, stride=1)
    x, _ = ws.batch(np.arange(len(ws)))
    session_of_samples = x[:, :, 0]
    assert (session_of_samples == session_of_samples[:, :1]).all()
    # Consecutive samples inside each window.
    assert (np.diff(x[:, :, 1], axis=1) == 1).all()
    assert len(ws) == sum(max(n - 127, 0) for n in lengths)
    assert 2 not in set(ws.index.session.tolist())  # 127 samples: no full window


def test_label_is_the_pose_at_the_last_sample():
    ws = WindowSet(_sessions([400, 300]), _identity_norm(), window=128, stride=64)
    x, y = ws.batch(np.arange(len(ws)))
    np.testing.assert_array_equal(y[:, 0], x[:, -1, 0])  # same session
    np.testing.assert_array_equal(y[:, 1], x[:, -1, 1])  # same sample index
    np.testing.assert_array_equal(ws.index.end[ws.index.session == 0], [127, 191, 255, 319, 383])


def test_window_index_strides():
    idx = window_index([128 + 64 * 3, 10], window=128, stride=64)
    assert len(idx) == 4 and set(idx.session.tolist()) == {0}
    assert len(window_index([1000], 128, 1)) == 873


def test_a_shifted_window_ends_later_but_never_past_its_session():
    ws = WindowSet(_sessions([400, 300]), _identity_norm(), window=128, stride=64)
    idx = np.arange(len(ws))
    x0, _ = ws.batch(idx)
    shift = np.full(len(ws), 63)
    x, y = ws.batch(idx, shift)
    ends = x[:, -1, 1].astype(int)  # channel 1 holds the sample's index in its session
    last = np.where(ws.index.session == 0, 399, 299)
    np.testing.assert_array_equal(ends, np.minimum(x0[:, -1, 1].astype(int) + 63, last))
    assert (x[:, :, 0] == x[:, :1, 0]).all()  # still one session per window
    np.testing.assert_array_equal(y[:, 1], x[:, -1, 1])  # the label follows the end
    np.testing.assert_array_equal(ws.batch(idx, np.zeros(len(ws), int))[0], x0)
