"""The HRI task as a learning environment: ``dm_env`` (:class:`~twin.env.hri_env.HriEnv`)
over the trial loop, a Gymnasium view of it (``gymnasium.make("twin/Hri-v0")``, registered
on import of this package), and PPO training of a speed policy (``twin learn``). See
docs/env.md."""

from __future__ import annotations

import gymnasium

if "twin/Hri-v0" not in gymnasium.registry:
    gymnasium.register("twin/Hri-v0", entry_point="twin.env.gym_env:GymHriEnv")
