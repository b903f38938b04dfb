"""Writing a learned actor in the format :class:`policies.learned.Learned` loads
(``actor.json`` + ``actor.safetensors``; no pickle), atomically."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from policies.features import FEATURES
from policies.learned import ACTOR_FORMAT, ACTOR_JSON, ACTOR_WEIGHTS
from twin.io import atomic_write_bytes, atomic_write_json


def write_actor(
    folder: Path,
    layers: list[tuple[np.ndarray, np.ndarray]],
    obs_mean: np.ndarray,
    obs_var: np.ndarray,
    record: dict,
    obs_clip: float = 10.0,
    obs_epsilon: float = 1e-8,
    horizon_s: float = 0.5,
) -> Path:
    """Write an actor: tanh MLP ``layers`` (weight (out, in), bias) and the observation
    normaliser; ``record`` (the training run: algorithm, steps, seed, ...) goes into
    ``actor.json`` beside the weights' sha256. Returns the folder."""
    from safetensors.numpy import save

    folder = Path(folder)
    tensors = {
        "obs_mean": np.asarray(obs_mean, np.float32),
        "obs_var": np.asarray(obs_var, np.float32),
    }
    for i, (w, b) in enumerate(layers):
        tensors[f"layer{i}.weight"] = np.ascontiguousarray(w, np.float32)
        tensors[f"layer{i}.bias"] = np.ascontiguousarray(b, np.float32)
    payload = save(tensors)
    atomic_write_bytes(folder / ACTOR_WEIGHTS, payload)
    atomic_write_json(
        folder / ACTOR_JSON,
        {
            "format": ACTOR_FORMAT,
            "features": list(FEATURES),
            "n_layers": len(layers),
            "hidden": [int(w.shape[0]) for w, _ in layers[:-1]],
            "activation": "tanh",
            "obs_clip": obs_clip,
            "obs_epsilon": obs_epsilon,
            "horizon_s": horizon_s,
            "weights_sha256": hashlib.sha256(payload).hexdigest(),
            **record,
        },
    )
    return folder
