"""Named random streams: every seed the twin derives comes from here.

A run takes one base seed (``--seed``) and records it. Each consumer of randomness draws
from its own named stream, keyed by what distinguishes its draws (a session, a trial)::

    rng = seeds.stream(seed, "donning", session)
    trial = seeds.derive(batch_seed, "trial", scenario_code, index)

The stream's entropy is ``[base_lo, base_hi, *keys, code]``: the base as two 32-bit words,
then the keys, then the stream's code, which is never 0. NumPy's ``SeedSequence`` treats
trailing zero words as absent (``[5, 1] == [5, 1, 0]``); ending every stream with a
non-zero code that differs between streams means two different (name, keys) pairs never
give the same entropy, whatever their lengths.
"""

from __future__ import annotations

import zlib

import numpy as np

from twin.errors import TwinError

#: The named streams and what each one draws. A new stream is one line here.
STREAMS: dict[str, str] = {
    "motion": "a synthetic arm motion (dataset sessions, `twin fmg simulate`)",
    "donning": "how the device sits on the body in one session",
    "sensor_noise": "the FSRs' per-sample noise and drift in one session",
    "session": "a dataset session's own seed (user, session index)",
    "trial": "a trial's seed in a batch (scenario code, trial index)",
    "scenario": "a trial's scenario draw (where the person reaches, when)",
    "library_session": "one session of a synthetic motion library",
    "split": "which sessions go to train / validation / test",
    "init": "model weights at initialisation (torch)",
    "masks": "the masked-pretraining masks",
    "shuffle": "the order of training batches",
    "tune": "hyper-parameter search samples",
    "importance": "the permutation-importance shuffles",
    "sessions_table": "the session subsets of the sessions-count table",
    "faults": "the emulated device's fault schedule",
    "learn": "the batch seed of one `twin learn` training environment (its index)",
    "dagger": "DAgger's teacher-or-student draws (round, environment)",
    "dagger_fit": "the student's initial weights and minibatch order in one DAgger round",
    "user_traits": "a new user's unmeasured body traits (the girdle rhythm's gain; the user)",
}

#: Largest base seed: two 32-bit words.
MAX_SEED = 2**64 - 1
_MAX_KEY = 2**32 - 1


def stream_code(name: str) -> int:
    """The stream's non-zero 32-bit code (CRC-32 of its name, low bit forced on).

    Raises:
        KeyError: ``name`` is not a declared stream.
    """
    if name not in STREAMS:
        raise KeyError(f"unknown random stream {name!r}; declared: {sorted(STREAMS)}")
    return zlib.crc32(name.encode()) | 1


def check_seed(seed: object, what: str = "--seed") -> int:
    """``seed`` as an int in [0, 2**64), else a one-line error naming ``what``.

    Raises:
        TwinError: not an integer or out of range.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise TwinError(f"{what}: expected an integer seed, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise TwinError(f"{what}: a seed is an integer in [0, 2**64), got {seed}")
    return int(seed)


def sequence(base: int, name: str, *keys: int) -> np.random.SeedSequence:
    """The ``SeedSequence`` of stream ``name`` for ``base`` and ``keys``.

    Args:
        base: the run's seed, in [0, 2**64).
        name: a stream declared in :data:`STREAMS`.
        keys: what tells this stream's draws apart (non-negative, < 2**32 each).
    """
    base = check_seed(base)
    for k in keys:
        if not 0 <= int(k) <= _MAX_KEY:
            raise ValueError(f"stream {name!r}: key {k} is outside [0, 2**32)")
    words = [base & 0xFFFFFFFF, base >> 32, *(int(k) for k in keys), stream_code(name)]
    return np.random.SeedSequence(words)


def stream(base: int, name: str, *keys: int) -> np.random.Generator:
    """A NumPy generator on stream ``name`` (see :func:`sequence`)."""
    return np.random.default_rng(sequence(base, name, *keys))


def derive(base: int, name: str, *keys: int) -> int:
    """A 63-bit seed on stream ``name``, for a consumer that takes a plain integer (torch,
    a nested generator, a record in metadata)."""
    state = sequence(base, name, *keys).generate_state(1, dtype=np.uint64)[0]
    return int(state >> np.uint64(1))


def name_key(text: str) -> int:
    """A stable 32-bit key for a name (a user, a scenario), independent of list order."""
    return zlib.crc32(text.encode())
