"""Gymnasium view of :class:`twin.env.hri_env.HriEnv`: ``gymnasium.make("twin/Hri-v0")``
after ``import twin.env`` (or ``gymnasium.make("twin.env:twin/Hri-v0")``).

``reset(seed=S)`` makes S the batch seed and starts at trial 0 (``options={"index": i}``
picks trial ``i``); a plain ``reset()`` goes on to the next trial. A finished episode's
``info`` holds the trial's ``outcome`` and ``trial_id``, as ``twin trials run`` scores it.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from twin.env.hri_env import HriEnv
from twin.env.reward import RewardConfig

ENV_ID = "twin/Hri-v0"


class GymHriEnv(gymnasium.Env):
    """The HRI trial as a Gymnasium environment (arguments as :class:`HriEnv`'s)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 (gymnasium's)

    def __init__(
        self,
        scenario: str = "blocking",
        seed: int = 0,
        checkpoint: str = "default",
        ticks_per_step: int = 5,
        raw_window: bool = False,
        reward: RewardConfig | dict | None = None,
        render_mode: str | None = None,
    ) -> None:
        if isinstance(reward, dict):
            reward = RewardConfig(**reward)
        self.hri = HriEnv(scenario, seed, checkpoint, ticks_per_step, raw_window, reward)
        obs_spec = self.hri.observation_spec()
        f = obs_spec["features"]
        features = spaces.Box(float(f.minimum), float(f.maximum), f.shape, np.float32)
        if raw_window:
            w = obs_spec["fsr_window"]
            self.observation_space: spaces.Space = spaces.Dict(
                {
                    "features": features,
                    "fsr_window": spaces.Box(
                        float(w.minimum), float(w.maximum), w.shape, np.float32
                    ),
                }
            )
        else:
            self.observation_space = features
        self.action_space = spaces.Box(0.0, 1.0, (1,), np.float32)
        self.render_mode = render_mode
        self._renderer: Any = None

    def _obs(self, observation: dict[str, np.ndarray]) -> Any:
        if self.hri.raw_window:
            return {k: np.asarray(v, np.float32) for k, v in observation.items()}
        return np.asarray(observation["features"], np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self.hri.seed = int(seed)
            self.hri.next_index = 0
        if options and "index" in options:
            self.hri.next_index = int(options["index"])
        ts = self.hri.reset()
        assert self.hri.config is not None
        return self._obs(ts.observation), {"trial_id": self.hri.config.trial_id}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict]:
        config = self.hri.config
        ts = self.hri.step(np.asarray(action, dtype=np.float32))
        info: dict = {}
        terminated = truncated = False
        if ts.last():
            result = self.hri.last_result
            assert result is not None and config is not None
            info = {"outcome": result.score.outcome, "trial_id": config.trial_id}
            terminated = ts.discount == 0.0
            truncated = not terminated
        return self._obs(ts.observation), float(ts.reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self.hri.physics.render(height=240, width=320)

    def close(self) -> None:
        self.hri.close()


def make_vector_env(n: int, **kwargs: Any) -> gymnasium.vector.AsyncVectorEnv:
    """``n`` environments in their own processes; environment ``k`` runs the trials of
    batch seed ``kwargs.get("seed", 0) + k`` (so no two meet the same person)."""
    base = int(kwargs.pop("seed", 0))

    def factory(k: int):
        return lambda: GymHriEnv(seed=base + k, **kwargs)

    return gymnasium.vector.AsyncVectorEnv([factory(k) for k in range(n)])
