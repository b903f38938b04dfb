"""The manifest: round trip, checksums, versions, clear errors."""

import json

import numpy as np
import pytest

from twin.data.build import write_dataset
from twin.data.manifest import load_session, read_manifest
from twin.data.session import SessionArrays
from twin.errors import DatasetError


def _sessions(users=("u0", "u1"), k=2, n=40):
    rng = np.random.default_rng(1)
    return [
        SessionArrays(
            np.arange(n) / 100.0,
            rng.integers(0, 1024, (n, 32)),
            rng.normal(size=(n, 3)),
            rng.normal(size=(n, 3)),
            {"user": u, "session_index": i, "seed": 10 * i},
        )
        for u in users
        for i in range(k)
    ]


def test_manifest_round_trip(tmp_path):
    m = write_dataset(tmp_path, _sessions(), seed=7, generator="tests:random")
    r = read_manifest(tmp_path)
    assert r == m
    assert r.users == ["u0", "u1"]
    assert [e.key for e in r.sessions] == ["u0/0", "u0/1", "u1/0", "u1/1"]
    assert r.sessions[1].seed == 10 and r.seed == 7
    assert all(len(e.sha256) == 64 for e in r.sessions)
    assert "numpy" in r.versions and r.format_version == 1
    s = load_session(tmp_path, r.sessions[2])
    assert len(s) == 40 and s.meta["user"] == "u1"


def test_checksum_mismatch_is_caught(tmp_path):
    m = write_dataset(tmp_path, _sessions(), seed=0, generator="tests:random")
    e = m.sessions[0]
    other = tmp_path / m.sessions[1].file
    (tmp_path / e.file).write_bytes(other.read_bytes())
    with pytest.raises(DatasetError, match=r"sha256 .* does not match"):
        load_session(tmp_path, e)
    (tmp_path / e.file).unlink()
    with pytest.raises(DatasetError, match="listed in the manifest as session u0/0 but missing"):
        load_session(tmp_path, e)


def test_bad_manifests(tmp_path):
    with pytest.raises(DatasetError, match="no manifest"):
        read_manifest(tmp_path)
    write_dataset(tmp_path, _sessions(), seed=0, generator="tests:random")
    path = tmp_path / "manifest.json"
    raw = json.loads(path.read_text())
    path.write_text(json.dumps({**raw, "format_version": 99}))
    with pytest.raises(DatasetError, match="format_version 99 is not supported"):
        read_manifest(tmp_path)
    raw["sessions"].append(raw["sessions"][0])
    path.write_text(json.dumps(raw))
    with pytest.raises(DatasetError, match="session u0/0 is listed twice"):
        read_manifest(tmp_path)
    path.write_text("{\n  oops")
    with pytest.raises(DatasetError, match="not valid JSON"):
        read_manifest(tmp_path)
    del raw["seed"]
    path.write_text(json.dumps(raw))
    with pytest.raises(DatasetError, match="missing or unexpected field"):
        read_manifest(tmp_path)
