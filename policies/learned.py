"""A learned speed policy: the actor ``twin learn`` trained (PPO, :mod:`twin.env.learn`),
run on the same feature vector the environment gives (:mod:`policies.features`).

Loaded from a folder of ``actor.json`` (what the actor is: features, layer sizes, the
observation normaliser's clip, the training run) and ``actor.safetensors`` (weights and the
normaliser's mean and variance), checked against each other and against the sha256 the JSON
records; nothing that executes code is loaded. ``--policy learned:DIR`` selects it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from policies.base import Decision, Observation
from policies.features import FEATURES, observation_features
from policies.speed_action import speed_decision

#: ``actor.json``'s format tag.
ACTOR_FORMAT = "fmg-twin-learned-actor/1"
ACTOR_JSON = "actor.json"
ACTOR_WEIGHTS = "actor.safetensors"


class ActorFileError(ValueError):
    """An actor folder that is missing, malformed or does not match its record."""


@dataclass
class Learned:
    """The trained actor as a policy: features -> normalise -> tanh MLP -> speed scale.

    Args:
        layers: (weight (out, in), bias (out,)) per layer, the last giving the action.
        obs_mean, obs_var: the observation normaliser (per feature).
        obs_clip: normalised features are clipped to +- this.
        obs_epsilon: added to the variance before the square root.
        horizon_s: the look-ahead the observation's ``robot_ahead`` spans (as in training).
        source: where the actor was loaded from.
    """

    layers: list[tuple[np.ndarray, np.ndarray]]
    obs_mean: np.ndarray
    obs_var: np.ndarray
    obs_clip: float = 10.0
    obs_epsilon: float = 1e-8
    horizon_s: float = 0.5
    source: str = ""
    _scale: np.ndarray = field(init=False, repr=False)

    name: ClassVar[str] = "learned"
    uses_ground_truth: ClassVar[bool] = False
    uses_estimate: ClassVar[bool] = True

    def __post_init__(self) -> None:
        self._scale = 1.0 / np.sqrt(self.obs_var + self.obs_epsilon)

    def reset(self) -> None:
        pass

    def speed_scale(self, features: np.ndarray) -> float:
        """The actor's deterministic action (the Gaussian's mean), clipped to [0, 1]."""
        h = np.clip((features - self.obs_mean) * self._scale, -self.obs_clip, self.obs_clip)
        for i, (w, b) in enumerate(self.layers):
            h = w @ h + b
            if i < len(self.layers) - 1:
                h = np.tanh(h)
        return float(np.clip(h[0], 0.0, 1.0))

    def decide(self, obs: Observation) -> Decision:
        return speed_decision(self.speed_scale(observation_features(obs)), "learned: ")

    @classmethod
    def load(cls, folder: str | Path) -> Learned:
        """The actor in ``folder`` (``actor.json`` + ``actor.safetensors``).

        Raises:
            ActorFileError: missing files, another format or feature list, a weights file
                whose sha256 is not the recorded one, mis-shaped or non-finite arrays.
        """
        from safetensors.numpy import load_file

        folder = Path(folder)
        meta_path, weights_path = folder / ACTOR_JSON, folder / ACTOR_WEIGHTS
        for p in (meta_path, weights_path):
            if not p.is_file():
                raise ActorFileError(f"{p}: no such file (a `twin learn --out` folder holds it)")
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ActorFileError(f"{meta_path}: not a JSON actor record ({exc})") from None
        if not isinstance(meta, dict) or meta.get("format") != ACTOR_FORMAT:
            raise ActorFileError(f"{meta_path}: expected format {ACTOR_FORMAT!r}")
        if list(meta.get("features", [])) != list(FEATURES):
            raise ActorFileError(
                f"{meta_path}: the actor was trained on other features than this version's "
                f"{len(FEATURES)} ({', '.join(FEATURES[:3])}, ...)"
            )
        digest = hashlib.sha256(weights_path.read_bytes()).hexdigest()
        if digest != meta.get("weights_sha256"):
            raise ActorFileError(
                f"{weights_path}: sha256 {digest[:12]}... is not the {ACTOR_JSON}'s record"
            )
        try:
            arrays = load_file(str(weights_path))
        except Exception as exc:  # safetensors raises its own error types
            raise ActorFileError(f"{weights_path}: not a safetensors file ({exc})") from None
        n_layers = int(meta.get("n_layers", 0))
        layers = []
        width = len(FEATURES)
        for i in range(n_layers):
            w, b = arrays.get(f"layer{i}.weight"), arrays.get(f"layer{i}.bias")
            if (
                w is None
                or b is None
                or w.ndim != 2
                or w.shape[1] != width
                or b.shape != w.shape[:1]
            ):
                raise ActorFileError(f"{weights_path}: layer {i} missing or mis-shaped")
            layers.append((w.astype(np.float64), b.astype(np.float64)))
            width = w.shape[0]
        if not layers or width != 1:
            raise ActorFileError(f"{weights_path}: the last layer must give one action")
        mean, var = arrays.get("obs_mean"), arrays.get("obs_var")
        if mean is None or var is None or mean.shape != (len(FEATURES),) or var.shape != mean.shape:
            raise ActorFileError(f"{weights_path}: observation normaliser missing or mis-shaped")
        every = [mean, var, *(a for layer in layers for a in layer)]
        if not all(np.isfinite(a).all() for a in every) or (var < 0).any():
            raise ActorFileError(f"{weights_path}: non-finite weights or a negative variance")
        return cls(
            layers=layers,
            obs_mean=mean.astype(np.float64),
            obs_var=var.astype(np.float64),
            obs_clip=float(meta.get("obs_clip", 10.0)),
            obs_epsilon=float(meta.get("obs_epsilon", 1e-8)),
            horizon_s=float(meta.get("horizon_s", 0.5)),
            source=str(folder),
        )
