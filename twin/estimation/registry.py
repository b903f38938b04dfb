"""Estimators by name: ``transformer`` (the paper's TST) and the baselines.

Every model maps normalised windows (B, H, C) to the normalised pose (B, 6) = [elbow xyz,
wrist xyz]; each module offers a frozen ``Config`` dataclass and a ``Model(n_channels,
window, cfg)`` class.
"""

from __future__ import annotations

import dataclasses
from types import ModuleType
from typing import Any

from torch import nn

from twin.errors import CheckpointError
from twin.estimation import (
    cnn1d,
    cnn_lstm,
    dlinear,
    fcnn,
    itransformer,
    ridge,
    transformer,
    tsmixer,
)

MODELS: dict[str, ModuleType] = {
    "transformer": transformer,
    "fcnn": fcnn,
    "cnn1d": cnn1d,
    "dlinear": dlinear,
    "cnn_lstm": cnn_lstm,
    "tsmixer": tsmixer,
    "itransformer": itransformer,
    "ridge": ridge,
}


def model_config(name: str, params: dict[str, Any] | None = None) -> Any:
    """The ``Config`` of model ``name`` with ``params`` overriding its defaults.

    Raises:
        CheckpointError: unknown model name or parameter.
    """
    if name not in MODELS:
        raise CheckpointError(f"unknown model {name!r}; choose one of {sorted(MODELS)}")
    cls = MODELS[name].Config
    fields = {f.name: f for f in dataclasses.fields(cls)}
    params = dict(params or {})
    unknown = sorted(set(params) - set(fields))
    if unknown:
        raise CheckpointError(
            f"model {name!r} has no parameter(s) {unknown}; it has {sorted(fields)}"
        )
    for key, value in params.items():
        if isinstance(value, list):  # JSON gives lists where the dataclass holds tuples
            params[key] = tuple(value)
    return cls(**params)


def build_model(
    name: str, n_channels: int, window: int, params: dict[str, Any] | None = None
) -> nn.Module:
    """A freshly initialised model (initialisation follows torch's global seed).

    The model carries its ``Config`` as ``model.cfg`` (what checkpoints record).
    """
    cfg = model_config(name, params)  # validates the name first
    model = MODELS[name].Model(n_channels, window, cfg)
    model.cfg = cfg
    return model


def config_dict(cfg: Any) -> dict[str, Any]:
    """A model ``Config`` as a JSON-ready dict (tuples as lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}
