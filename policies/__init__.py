"""Robot-side decision plug-ins. Each policy is one module; ``POLICIES`` names them.

A policy spec is a name, a name with parameters (``pause_resume:clearance_m=0.25``, any of
the policy's numeric or boolean fields, comma-separated: what ``twin trials frontier``
sweeps), or ``learned:DIR`` (a trained actor, :mod:`policies.learned`)."""

from __future__ import annotations

import dataclasses
import math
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


def parse_parameters(name: str, text: str) -> dict[str, float | bool]:
    """``key=value,key=value`` for policy ``name``: its numeric or boolean fields only.

    Raises:
        ValueError: an unknown field, a malformed pair or a non-finite value.
    """
    cls = POLICIES[name]
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    out: dict[str, float | bool] = {}
    for pair in text.split(","):
        key, eq, value = pair.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or key not in fields or key.startswith("_"):
            known = sorted(k for k in fields if not k.startswith("_"))
            raise ValueError(f"policy {name}: {pair!r} is not FIELD=VALUE for a field of {known}")
        if isinstance(getattr(cls(), key), bool):
            if value not in ("true", "false"):
                raise ValueError(f"policy {name}: {key} takes true or false, got {value!r}")
            out[key] = value == "true"
            continue
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"policy {name}: {key}={value!r} is not a number") from None
        if not math.isfinite(number):
            raise ValueError(f"policy {name}: {key}={value!r} is not finite")
        out[key] = number
    return out


def make_policy(name: str) -> Policy:
    """A fresh policy from its spec: a name of ``POLICIES``, ``NAME:FIELD=VALUE,...``, or
    ``learned:DIR``.

    Raises:
        ValueError: an unknown name or field, or an actor folder that does not load (the
            message names the file).
    """
    if name.startswith(LEARNED_PREFIX):
        folder = name[len(LEARNED_PREFIX) :]
        if not folder:
            raise ValueError("learned needs its folder: --policy learned:DIR")
        try:
            return Learned.load(folder)
        except ActorFileError as exc:
            raise ValueError(str(exc)) from None
    base, sep, params = name.partition(":")
    if base not in POLICIES:
        choices = [*sorted(POLICIES), "learned:DIR"]
        raise ValueError(f"unknown policy {name!r}; choose one of {choices}") from None
    if not sep:
        return POLICIES[base]()
    return POLICIES[base](**parse_parameters(base, params))


def policy_label(name: str) -> str:
    """A file-safe label for a policy spec (trial ids, batch files): the name itself,
    ``NAME-FIELD=VALUE-...`` for parameters, ``learned-<folder name>`` for ``learned:DIR``."""
    if name.startswith(LEARNED_PREFIX):
        stem = Path(name[len(LEARNED_PREFIX) :]).name or "actor"
        safe = "".join(c if c.isalnum() or c in "_-." else "_" for c in stem).lstrip(".")
        return f"{Learned.name}-{safe or 'actor'}"
    base, sep, params = name.partition(":")
    if not sep:
        return name
    safe = "".join(c if c.isalnum() or c in "_-.=" else "-" for c in params.replace(",", "-"))
    return f"{base}-{safe}"


__all__ = [
    "LEARNED_PREFIX",
    "POLICIES",
    "Action",
    "Decision",
    "Observation",
    "Policy",
    "make_policy",
    "parse_parameters",
    "policy_label",
]
