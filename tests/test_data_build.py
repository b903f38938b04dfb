"""Building a dataset through the generator seam: seeds, workers, determinism, errors.

The generator here is this test's own random-array stand-in for the twin (the real one
is wired to the FMG device model); it checks the plumbing, not the signals.
"""

import numpy as np
import pytest

from twin.data.build import build_dataset, resolve_generator, session_seed
from twin.data.manifest import load_session, read_manifest
from twin.data.session import SessionArrays
from twin.errors import DatasetError

GEN = "test_data_build:random_session"


def random_session(user: str, session_index: int, n_samples: int, seed: int) -> SessionArrays:
    rng = np.random.default_rng(seed)
    return SessionArrays(
        np.arange(n_samples) / 100.0,
        rng.integers(0, 1024, (n_samples, 32)),
        rng.normal(size=(n_samples, 3)),
        rng.normal(size=(n_samples, 3)),
        {"generator_note": f"{user}-{session_index}"},
    )


def short_session(user: str, session_index: int, n_samples: int, seed: int) -> SessionArrays:
    return random_session(user, session_index, n_samples - 1, seed)


def test_build_writes_sessions_and_manifest(tmp_path):
    m = build_dataset(tmp_path, ["a", "b"], 3, 60, seed=5, generator=GEN, progress=False)
    assert [e.key for e in m.sessions] == [f"{u}/{k}" for u in "ab" for k in range(3)]
    assert read_manifest(tmp_path) == m
    s = load_session(tmp_path, m.sessions[4])
    assert s.meta["user"] == "b" and s.meta["session_index"] == 1
    assert s.meta["seed"] == m.sessions[4].seed == session_seed(5, "b", 1)
    assert s.meta["generator_note"] == "b-1"
    assert len({e.seed for e in m.sessions}) == 6  # every donning draws its own


def test_parallel_build_is_identical_and_order_free(tmp_path):
    one = build_dataset(tmp_path / "1", ["a", "b"], 2, 50, 3, GEN, workers=1, progress=False)
    two = build_dataset(tmp_path / "2", ["b", "a"], 2, 50, 3, GEN, workers=2, progress=False)
    sha_one = {e.key: e.sha256 for e in one.sessions}
    sha_two = {e.key: e.sha256 for e in two.sessions}
    assert sha_one == sha_two


def test_generator_errors_are_clear(tmp_path):
    with pytest.raises(DatasetError, match=r"cannot import twin\.no_such_module"):
        build_dataset(tmp_path, ["a"], 1, 10, 0, "twin.no_such_module:gen", progress=False)
    with pytest.raises(DatasetError, match="must be given as 'module:function'"):
        resolve_generator("nocolon")
    with pytest.raises(DatasetError, match="returned 9 samples for a/0, asked for 10"):
        build_dataset(tmp_path, ["a"], 1, 10, 0, "test_data_build:short_session", progress=False)
    with pytest.raises(DatasetError, match="users must be distinct"):
        build_dataset(tmp_path, ["a", "a"], 1, 10, 0, GEN, progress=False)


def test_rebuild_keeps_finished_sessions_and_redoes_broken_ones(tmp_path):
    first = build_dataset(tmp_path, ["a"], 3, 40, 2, GEN, progress=False)
    files = [tmp_path / e.file for e in first.sessions]
    mtimes = [p.stat().st_mtime_ns for p in files]
    files[1].write_bytes(files[1].read_bytes()[:100])  # an interrupted write of session 1
    again = build_dataset(tmp_path, ["a"], 3, 40, 2, GEN, progress=False)
    assert again.sessions == first.sessions
    assert files[0].stat().st_mtime_ns == mtimes[0] and files[2].stat().st_mtime_ns == mtimes[2]
    # Another seed names other sessions: the files are generated again.
    other = build_dataset(tmp_path, ["a"], 3, 40, 3, GEN, progress=False)
    assert all(a.sha256 != b.sha256 for a, b in zip(other.sessions, first.sessions, strict=True))


def test_rebuild_regenerates_a_tampered_session_instead_of_vouching_for_it(tmp_path):
    first = build_dataset(tmp_path, ["a"], 2, 40, 2, GEN, progress=False)
    path = tmp_path / first.sessions[0].file
    with np.load(path) as z:
        arrays = dict(z)
    arrays["counts"] = arrays["counts"].copy()
    arrays["counts"][5, 3] = (int(arrays["counts"][5, 3]) + 1) % 1024  # a valid-looking edit
    np.savez_compressed(path, **arrays)
    again = build_dataset(tmp_path, ["a"], 2, 40, 2, GEN, progress=False)
    assert again.sessions == first.sessions  # regenerated: the original digest, not the edit's
    load_session(tmp_path, again.sessions[0])  # and the file matches it


def test_an_interrupted_build_resumes_without_rebuilding(tmp_path):
    first = build_dataset(tmp_path, ["a"], 2, 40, 2, GEN, progress=False)
    files = [tmp_path / e.file for e in first.sessions]
    mtimes = [p.stat().st_mtime_ns for p in files]
    # As a build that was killed before its manifest: the digests file is what it left.
    import json

    (tmp_path / ".build-digests.json").write_text(
        json.dumps({e.file: e.sha256 for e in first.sessions})
    )
    (tmp_path / "manifest.json").unlink()
    again = build_dataset(tmp_path, ["a"], 2, 40, 2, GEN, progress=False)
    assert again.sessions == first.sessions
    assert [p.stat().st_mtime_ns for p in files] == mtimes
    assert not (tmp_path / ".build-digests.json").exists()


#: A generator whose resume key (its model version) the test changes between builds.
KEYED_MODEL = {"version": 1}


def keyed_session(user: str, session_index: int, n_samples: int, seed: int) -> SessionArrays:
    s = random_session(user, session_index, n_samples, seed + KEYED_MODEL["version"])
    return s


keyed_session.resume_key = lambda: dict(KEYED_MODEL)  # type: ignore[attr-defined]


def test_a_changed_resume_key_rebuilds_the_sessions(tmp_path):
    gen = "test_data_build:keyed_session"
    first = build_dataset(tmp_path, ["a"], 2, 30, 1, gen, progress=False)
    assert load_session(tmp_path, first.sessions[0]).meta["resume_key"] == {"version": 1}
    same = build_dataset(tmp_path, ["a"], 2, 30, 1, gen, progress=False)
    assert same.sessions == first.sessions
    KEYED_MODEL["version"] = 2
    try:
        changed = build_dataset(tmp_path, ["a"], 2, 30, 1, gen, progress=False)
    finally:
        KEYED_MODEL["version"] = 1
    assert all(a.sha256 != b.sha256 for a, b in zip(changed.sessions, first.sessions, strict=True))
