"""Robot-side decision plug-ins. Each policy is one module; ``POLICIES`` names them, and
``learned:DIR`` names a trained actor (:mod:`policies.learned`)."""

from __future__ import annotations

from pathlib import Path

from policies.base import Action, Decision, Observation, Policy
from policies.calibrated import Calibrated
from policies.failsafe_only import FailSafeOnly
from policies.learned import ActorFileError, Learned
from policies.none import NoStop
from policies.oracle import Oracle
from policies.pause_resume import PauseResume
from policies.ssm import SpeedSeparation

POLICIES: dict[str, type[Policy]] = {
    PauseResume.name: PauseResume,
    Calibrated.name: Calibrated,
    SpeedSeparation.name: SpeedSeparation,
    Oracle.name: Oracle,
    NoStop.name: NoStop,
    FailSafeOnly.name: FailSafeOnly,
}


#: ``learned:DIR``: the actor ``twin learn --out DIR`` wrote.
LEARNED_PREFIX = Learned.name + ":"


def make_policy(name: str) -> Policy:
    """A fresh policy by name: one of ``POLICIES``, or ``learned:DIR``.

    Raises:
        ValueError: an unknown name, or an actor folder that does not load (the message
            names the file).
    """
    if name.startswith(LEARNED_PREFIX):
        folder = name[len(LEARNED_PREFIX) :]
        if not folder:
            raise ValueError("learned needs its folder: --policy learned:DIR")
        try:
            return Learned.load(folder)
        except ActorFileError as exc:
            raise ValueError(str(exc)) from None
    try:
        return POLICIES[name]()
    except KeyError:
        choices = [*sorted(POLICIES), "learned:DIR"]
        raise ValueError(f"unknown policy {name!r}; choose one of {choices}") from None


def policy_label(name: str) -> str:
    """A file-safe label for a policy name (trial ids, batch files): the name itself, or
    ``learned-<folder name>`` for ``learned:DIR``."""
    if name.startswith(LEARNED_PREFIX):
        stem = Path(name[len(LEARNED_PREFIX) :]).name or "actor"
        safe = "".join(c if c.isalnum() or c in "_-." else "_" for c in stem).lstrip(".")
        return f"{Learned.name}-{safe or 'actor'}"
    return name


__all__ = [
    "LEARNED_PREFIX",
    "POLICIES",
    "Action",
    "Decision",
    "Observation",
    "Policy",
    "make_policy",
    "policy_label",
]
