"""``twin learn``: PPO (stable-baselines3) on the HRI environment, the actor exported to
safetensors with its observation normaliser (:mod:`twin.env.actor`), a learning curve.

Training meets other people than evaluation: environment ``k`` runs the trials of batch
seed ``seeds.derive(seed, "learn", k)`` and alternates the scenarios (blocking, natural),
so ``twin trials run --seed 0 --policy learned:DIR`` scores it on trials it never saw.
stable-baselines3's own save format (pickle) is never written or read.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from twin import seeds
from twin.env.actor import write_actor
from twin.env.reward import RewardConfig
from twin.io import atomic_path, atomic_write_json

#: Scenarios the training environments alternate.
TRAIN_SCENARIOS = ("blocking", "natural")
#: Actor and critic: two tanh layers of 64 (stable-baselines3's default MLP).
HIDDEN = (64, 64)


def _make_env(scenario: str, batch_seed: int, checkpoint: str, ticks_per_step: int):
    def factory():
        from twin.env.gym_env import GymHriEnv

        return GymHriEnv(
            scenario=scenario, seed=batch_seed, checkpoint=checkpoint, ticks_per_step=ticks_per_step
        )

    return factory


def learn(
    out: Path,
    steps: int,
    seed: int,
    envs: int = 2,
    checkpoint: str = "default",
    ticks_per_step: int = 5,
    progress: bool = True,
    max_wall_s: float | None = None,
) -> dict:
    """Train a speed policy with PPO and write it to ``out``.

    Args:
        out: folder: ``actor.json`` + ``actor.safetensors`` (``--policy learned:DIR``),
            ``training.json`` (per-episode log), ``learning_curve.png``.
        steps: environment steps (agent actions) in all.
        seed: seed of the network, PPO's sampling and the training people.
        envs: environment processes (one per core).
        checkpoint: the estimator the environments run.
        ticks_per_step: control ticks per agent step.
        progress: show a progress bar.
        max_wall_s: stop after this many wall seconds even if ``steps`` are not done (the
            actor as it stands is exported; the summary says so).

    Returns:
        The training summary (also in ``training.json``).
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import SubprocVecEnv, VecMonitor, VecNormalize
    from tqdm import tqdm

    seeds.check_seed(seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    reward = RewardConfig()
    batch_seeds = [seeds.derive(seed, "learn", k) % 2**31 for k in range(envs)]
    scenarios = [TRAIN_SCENARIOS[k % len(TRAIN_SCENARIOS)] for k in range(envs)]
    factories = [
        _make_env(scenarios[k], batch_seeds[k], checkpoint, ticks_per_step) for k in range(envs)
    ]
    venv = VecNormalize(
        VecMonitor(SubprocVecEnv(factories, start_method="fork")),
        norm_obs=True,
        norm_reward=True,
        clip_obs=10.0,
        gamma=0.99,
    )
    torch.manual_seed(seed)
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=256,
        batch_size=128,
        n_epochs=5,
        learning_rate=3e-4,
        gamma=0.99,
        gae_lambda=0.95,
        ent_coef=0.0,
        seed=seed,
        device="cpu",
        policy_kwargs={
            "net_arch": {"pi": list(HIDDEN), "vf": list(HIDDEN)},
            "activation_fn": torch.nn.Tanh,
        },
        verbose=0,
    )
    episodes: list[dict] = []

    class Log(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.bar = tqdm(total=steps, desc="learn", unit="step", disable=not progress)

        def _on_step(self) -> bool:
            self.bar.update(len(self.locals["infos"]))
            if max_wall_s is not None and time.perf_counter() - t0 > max_wall_s:
                stopped[0] = True
                return False
            for info in self.locals["infos"]:
                ep = info.get("episode")
                if ep is not None:
                    episodes.append(
                        {
                            "step": int(self.num_timesteps),
                            "return": float(ep["r"]),
                            "length": int(ep["l"]),
                            "outcome": info.get("outcome"),
                            "trial_id": info.get("trial_id"),
                        }
                    )
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    stopped = [False]
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=Log())
    wall_s = time.perf_counter() - t0
    venv.close()

    pi: list[Any] = [
        m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)
    ]
    pi.append(model.policy.action_net)
    layers = [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in pi]
    rms: Any = venv.obs_rms  # one RunningMeanStd: the observation is a Box
    summary: dict[str, Any] = {
        "algo": "ppo",
        "library": "stable-baselines3",
        "steps": int(model.num_timesteps),
        "seed": seed,
        "envs": envs,
        "train_batch_seeds": batch_seeds,
        "train_scenarios": scenarios,
        "checkpoint": checkpoint,
        "ticks_per_step": ticks_per_step,
        "reward": reward.as_dict(),
        "episodes": len(episodes),
        "wall_s": round(wall_s, 1),
        "steps_asked": steps,
        "stopped_by_wall_limit": stopped[0],
    }
    write_actor(out, layers, rms.mean, rms.var, summary, obs_clip=float(venv.clip_obs))
    atomic_write_json(out / "training.json", {**summary, "episode_log": episodes})
    plot_curve(out / "learning_curve.png", episodes, summary)
    return summary


def plot_curve(path: Path, episodes: list[dict], summary: dict) -> None:
    """Episode return and outcome shares against environment steps (PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_o) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    if episodes:
        x = np.array([e["step"] for e in episodes])
        r = np.array([e["return"] for e in episodes])
        ax_r.plot(x, r, ".", alpha=0.4, label="episode")
        # Trailing running means over k episodes (no padding at the ends).
        k = max(1, len(r) // 10)
        xk = x[k - 1 :]
        ax_r.plot(xk, np.convolve(r, np.ones(k) / k, mode="valid"), "-", label=f"mean of {k}")
        for outcome in ("success", "missed_stop", "unnecessary_stop"):
            hit = np.array([e["outcome"] == outcome for e in episodes], float)
            ax_o.plot(xk, np.convolve(hit, np.ones(k) / k, mode="valid"), label=outcome)
    else:
        ax_r.text(0.5, 0.5, "no episode finished", ha="center", transform=ax_r.transAxes)
    ax_r.set_ylabel("return")
    ax_o.set_ylabel("share (running mean)")
    ax_o.set_xlabel("environment steps")
    if episodes:
        ax_r.legend()
        ax_o.legend()
    algo = str(summary.get("algo", "ppo")).upper()
    fig.suptitle(f"{algo} on twin/Hri-v0, seed {summary['seed']}, {summary['steps']} steps")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp)
    plt.close(fig)


def read_training(folder: Path) -> dict:
    """The ``training.json`` of a ``twin learn`` folder."""
    return json.loads((Path(folder) / "training.json").read_text())
