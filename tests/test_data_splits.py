"""Splits by session and by user: whole sessions, disjoint roles, seeded."""

import pytest

from twin.data.manifest import Manifest, SessionEntry
from twin.data.splits import Split, split_by_session, split_by_user
from twin.errors import DatasetError


def _manifest(users=("u0", "u1", "u2"), k=5) -> Manifest:
    entries = [
        SessionEntry(f"{u}_s{i:03d}.npz", u, i, i, 100, "0" * 64) for u in users for i in range(k)
    ]
    return Manifest(entries, seed=0, generator="tests:none", sample_rate_hz=100.0)


def test_by_session():
    m = _manifest()
    s = split_by_session(m, n_val=1, n_test=2, seed=3)
    assert len(s.val) == 3 and len(s.test) == 6 and len(s.train) == 6
    assert set(s.train) | set(s.val) | set(s.test) == {e.key for e in m.sessions}
    for u in m.users:
        assert sum(k.startswith(u + "/") for k in s.test) == 2
    assert split_by_session(m, 1, 2, seed=3) == s
    assert split_by_session(m, 1, 2, seed=4) != s
    with pytest.raises(DatasetError, match="user u0 has 5 session"):
        split_by_session(m, n_val=2, n_test=3)


def test_by_user():
    m = _manifest()
    s = split_by_user(m, ["u1"], n_val=1, seed=0)
    assert sorted(s.test) == [f"u1/{i}" for i in range(5)]
    assert not any(k.startswith("u1/") for k in s.train + s.val)
    assert len(s.val) == 2 and len(s.train) == 8
    with pytest.raises(DatasetError, match=r"test user\(s\) \['u9'\] not in the dataset"):
        split_by_user(m, ["u9"])
    with pytest.raises(DatasetError, match="at least one training user"):
        split_by_user(m, ["u0", "u1", "u2"])


def test_overlap_is_refused():
    with pytest.raises(DatasetError, match="in both train and test"):
        Split(("a/0",), (), ("a/0",), "by_session", 0)
