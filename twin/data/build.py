"""Building a dataset from a session generator, in parallel, with a manifest.

The generator is the seam to the twin: a function that, for a user, a session index (one
donning of the device), a sample count and a seed, simulates the body and the device and
returns a :class:`SessionArrays`. ``twin dataset build`` imports it by name, so the FMG
device model plugs in without this module knowing it.

Sessions are units of work on a backend (twin.backends: local processes or Ray): a worker
generates one, the driver writes it. A build is resumable: a session file already there
with this generator, seed, length and resume key (the generator's ``resume_key()``, e.g. the
device model and donning spec ids; :func:`resume_key`) is kept, not generated again.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import importlib
import json
import platform
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from twin import seeds
from twin.backends import check_backend, map_units
from twin.data.manifest import (
    Manifest,
    SessionEntry,
    read_manifest,
    write_manifest,
)
from twin.data.session import SessionArrays, read_session, write_session
from twin.errors import DatasetError
from twin.frames import SAMPLE_RATE_HZ
from twin.io import atomic_write_json, sha256_file

SessionGenerator = Callable[[str, int, int, int], SessionArrays]
"""``(user, session_index, n_samples, seed) -> SessionArrays``; the device is re-donned
for every session index, and everything random derives from ``seed``."""

DEFAULT_GENERATOR = "twin.data.generate:generate_session"


def resolve_generator(spec: str) -> SessionGenerator:
    """Imports a generator from ``module:function``.

    Raises:
        DatasetError: the module or function cannot be imported.
    """
    module_name, _, func_name = spec.partition(":")
    if not module_name or not func_name:
        raise DatasetError(f"generator {spec!r} must be given as 'module:function'")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise DatasetError(
            f"generator {spec!r}: cannot import {module_name} ({exc}); the twin's session "
            "generator is wired there by the FMG device model"
        ) from exc
    func = getattr(module, func_name, None)
    if not callable(func):
        raise DatasetError(f"generator {spec!r}: {module_name} has no function {func_name}")
    return func


def session_seed(base_seed: int, user: str, session_index: int) -> int:
    """A session's seed, independent of the order in which users are listed."""
    return seeds.derive(base_seed, "session", seeds.name_key(user), session_index)


def session_file_name(user: str, session_index: int) -> str:
    """``<user>_s<kkk>.npz``."""
    return f"{user}_s{session_index:03d}.npz"


def _build_one(generator_spec: str, user: str, k: int, n_samples: int, seed: int) -> SessionArrays:
    """One session, a pure function of its arguments (runs in a worker)."""
    generator = resolve_generator(generator_spec)
    s = generator(user, k, n_samples, seed)
    if not isinstance(s, SessionArrays):
        raise DatasetError(f"{generator_spec} returned {type(s).__name__}, not SessionArrays")
    if len(s) != n_samples:
        raise DatasetError(
            f"{generator_spec} returned {len(s)} samples for {user}/{k}, asked for {n_samples}"
        )
    key = resume_key(generator_spec)
    s.meta = {
        **s.meta,
        **({"resume_key": key} if key is not None else {}),
        "user": user,
        "session_index": k,
        "seed": seed,
        "generator": generator_spec,
    }
    return s


def _entry(out: Path, user: str, k: int, n_samples: int, seed: int) -> SessionEntry:
    name = session_file_name(user, k)
    return SessionEntry(name, user, k, seed, n_samples, sha256_file(out / name))


#: Digests of the sessions written so far, while a build runs (removed once the manifest is).
BUILD_DIGESTS = ".build-digests.json"


def _recorded_digests(out: Path) -> dict[str, str]:
    """File name -> sha256 of the sessions an earlier build wrote here: its manifest's, and
    those of an interrupted build (``BUILD_DIGESTS``, kept as each session lands)."""
    digests: dict[str, str] = {}
    if (out / "manifest.json").is_file():
        with contextlib.suppress(DatasetError):
            digests.update({e.file: e.sha256 for e in read_manifest(out).sessions})
    with contextlib.suppress(OSError, ValueError):
        partial = json.loads((out / BUILD_DIGESTS).read_text())
        if isinstance(partial, dict):
            digests.update({str(k): str(v) for k, v in partial.items()})
    return digests


def resume_key(generator: str) -> dict | None:
    """What else a kept session must have been made with: the generator's ``resume_key()``.

    A generator may carry a ``resume_key`` attribute, a function returning a JSON-able dict
    (the twin's: the donning spec and the device model's ids); a session file whose
    ``meta["resume_key"]`` differs is built again. None when the generator has none.
    """
    key = getattr(resolve_generator(generator), "resume_key", None)
    return dict(key()) if callable(key) else None


def _already_built(
    out: Path, generator: str, user: str, k: int, n: int, seed: int, digests: dict[str, str]
) -> bool:
    """A whole session file from this generator, seed, length and resume key that an
    earlier build wrote and recorded: its sha256 must be the manifest's, else it is built
    again (a tampered or foreign file is never vouched for with a fresh digest)."""
    path = out / session_file_name(user, k)
    if not path.is_file():
        return False
    if digests.get(path.name) != sha256_file(path):
        return False
    try:
        s = read_session(path)
    except DatasetError:
        return False  # half a file or another format: built again
    made_by = (s.meta.get("generator"), s.meta.get("seed"), s.meta.get("user"))
    key = resume_key(generator)
    same_key = key is None or s.meta.get("resume_key") == key
    return len(s) == n and made_by == (generator, seed, user) and same_key


def build_dataset(
    out_dir: Path,
    users: Sequence[str],
    n_sessions: int,
    n_samples: int,
    seed: int,
    generator: str = DEFAULT_GENERATOR,
    workers: int = 1,
    progress: bool = True,
    backend: str = "local",
    address: str | None = None,
) -> Manifest:
    """Builds ``n_sessions`` x ``n_samples`` per user into ``out_dir`` and writes the manifest.

    Args:
        out_dir: dataset folder (created; a session file there from the same generator,
            seed and length is kept, any other of the same name is replaced).
        users: user ids.
        n_sessions: sessions (donnings) per user.
        n_samples: samples per session.
        seed: base seed; each session's seed derives from it, the user and the index.
        generator: import path ``module:function`` of a :data:`SessionGenerator`.
        workers: parallel processes (1: in this process), or the CPUs of a local Ray runtime.
        progress: show a progress bar.
        backend: ``local`` or ``ray`` (see twin.backends).
        address: Ray cluster address (None: a local Ray runtime).

    Returns:
        The manifest written to ``out_dir/manifest.json``.
    """
    if not users:
        raise DatasetError("no users given")
    if len(set(users)) != len(users):
        raise DatasetError(f"users must be distinct, got {list(users)}")
    bad = [u for u in users if not u or "/" in u or u != u.strip()]
    if bad:
        raise DatasetError(f"user ids must be non-empty file-safe names, got {bad}")
    if n_sessions < 1 or n_samples < 1:
        raise DatasetError("--sessions and --samples must be positive")
    check_backend(backend)
    resolve_generator(generator)  # fail before starting workers
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [
        (generator, u, k, n_samples, session_seed(seed, u, k))
        for u in users
        for k in range(n_sessions)
    ]
    digests = _recorded_digests(out)
    todo = [job for job in jobs if not _already_built(out, *job, digests)]
    bar = tqdm(total=len(jobs), desc="sessions", unit="session", disable=not progress)
    bar.update(len(jobs) - len(todo))

    def on_result(i: int, s: SessionArrays) -> None:
        _, user, k, _, _ = todo[i]
        path = out / session_file_name(user, k)
        write_session(path, s)
        digests[path.name] = sha256_file(path)
        atomic_write_json(out / BUILD_DIGESTS, digests)
        bar.update()

    map_units(_build_one, todo, backend, address, workers, on_result)
    bar.close()
    entries = [_entry(out, u, k, n, sd) for _, u, k, n, sd in jobs]
    manifest = _write_manifest(out, entries, seed, generator)
    (out / BUILD_DIGESTS).unlink(missing_ok=True)  # the manifest vouches for them now
    return manifest


def write_dataset(
    out_dir: Path, sessions: Sequence[SessionArrays], seed: int, generator: str
) -> Manifest:
    """Writes in-memory sessions (e.g. converted recordings) as a dataset folder.

    Each session's ``meta`` must name its ``user`` and ``session_index``; its ``seed`` is
    recorded when present (else -1).

    Raises:
        DatasetError: a session lacks its user or index, or two share them.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for i, s in enumerate(sessions):
        try:
            user, k = str(s.meta["user"]), int(s.meta["session_index"])
        except (KeyError, TypeError, ValueError) as exc:
            raise DatasetError(f"session {i}: meta must hold 'user' and 'session_index'") from exc
        name = session_file_name(user, k)
        write_session(out / name, s)
        seed_k = int(s.meta.get("seed", -1))
        entries.append(SessionEntry(name, user, k, seed_k, len(s), sha256_file(out / name)))
    if len({e.key for e in entries}) != len(entries):
        raise DatasetError("two sessions share a user and session_index")
    return _write_manifest(out, entries, seed, generator)


def _write_manifest(out: Path, entries: list, seed: int, generator: str) -> Manifest:
    """The manifest of the sessions written to ``out``, stamped with versions and time."""
    manifest = Manifest(
        sessions=entries,
        seed=seed,
        generator=generator,
        sample_rate_hz=SAMPLE_RATE_HZ,
        versions=package_versions(),
        created_utc=dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    )
    write_manifest(out, manifest)
    return manifest


def package_versions() -> dict[str, str]:
    """Versions that decide what a build produces."""
    import importlib.metadata as md

    versions = {"python": platform.python_version(), "numpy": np.__version__}
    for dist in ("fmg-twin", "mujoco", "myo-sim"):
        try:
            versions[dist] = md.version(dist)
        except md.PackageNotFoundError:
            versions[dist] = "not installed"
    return versions
