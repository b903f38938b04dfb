"""Train/validation/test splits by session or by user, never by window.

Windows of one session overlap and share a donning, so a split that scattered them would
leak; a split here lists whole sessions by key (``user/index``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from twin.data.manifest import Manifest
from twin.errors import DatasetError


@dataclass(frozen=True)
class Split:
    """Session keys per role.

    Attributes:
        train: sessions to fit on (and to fit the normaliser on).
        val: sessions for early stopping.
        test: held-out sessions.
        kind: ``by_session`` or ``by_user``.
        seed: the seed that chose the sessions.
    """

    train: tuple[str, ...]
    val: tuple[str, ...]
    test: tuple[str, ...]
    kind: str
    seed: int

    def __post_init__(self) -> None:
        roles = {"train": self.train, "val": self.val, "test": self.test}
        for a, b in (("train", "val"), ("train", "test"), ("val", "test")):
            both = set(roles[a]) & set(roles[b])
            if both:
                raise DatasetError(f"split puts session(s) {sorted(both)} in both {a} and {b}")
        if not self.train:
            raise DatasetError("split leaves no training session")

    def to_json(self) -> str:
        """JSON of the split (lists of keys)."""
        return json.dumps(asdict(self), indent=2)

    @classmethod
    def from_dict(cls, d: dict) -> Split:
        """Inverse of :meth:`to_json` after ``json.loads``."""
        return cls(
            train=tuple(d["train"]),
            val=tuple(d["val"]),
            test=tuple(d["test"]),
            kind=str(d["kind"]),
            seed=int(d["seed"]),
        )


def split_by_session(manifest: Manifest, n_val: int = 1, n_test: int = 1, seed: int = 0) -> Split:
    """Per user, ``n_val`` sessions for validation, ``n_test`` for test, the rest to train.

    Raises:
        DatasetError: a user has too few sessions.
    """
    rng = np.random.default_rng(seed)
    train: list[str] = []
    val: list[str] = []
    test: list[str] = []
    for user in manifest.users:
        keys = [e.key for e in manifest.sessions if e.user == user]
        if len(keys) < n_val + n_test + 1:
            raise DatasetError(
                f"user {user} has {len(keys)} session(s); a split by session needs at least "
                f"{n_val + n_test + 1} ({n_val} val, {n_test} test, 1 train)"
            )
        order = [keys[i] for i in rng.permutation(len(keys))]
        val += order[:n_val]
        test += order[n_val : n_val + n_test]
        train += order[n_val + n_test :]
    return Split(tuple(sorted(train)), tuple(sorted(val)), tuple(sorted(test)), "by_session", seed)


def split_by_user(
    manifest: Manifest, test_users: Sequence[str], n_val: int = 1, seed: int = 0
) -> Split:
    """All sessions of ``test_users`` to test; of the others, ``n_val`` per user to validation.

    Raises:
        DatasetError: an unknown test user, or no user left to train on.
    """
    users = manifest.users
    unknown = sorted(set(test_users) - set(users))
    if unknown:
        raise DatasetError(f"test user(s) {unknown} not in the dataset (users: {users})")
    rest = Manifest(
        sessions=[e for e in manifest.sessions if e.user not in test_users],
        seed=manifest.seed,
        generator=manifest.generator,
        sample_rate_hz=manifest.sample_rate_hz,
    )
    if not rest.sessions:
        raise DatasetError("a split by user needs at least one training user")
    inner = split_by_session(rest, n_val=n_val, n_test=0, seed=seed)
    test = tuple(sorted(e.key for e in manifest.sessions if e.user in test_users))
    return Split(inner.train, inner.val, test, "by_user", seed)
