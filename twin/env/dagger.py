"""``twin learn --algo dagger``: a speed policy that imitates the oracle.

The oracle decides on the true arm pose. The student sees only what ``learned:DIR`` sees
in a trial: the estimate's feature vector (:mod:`policies.features`). DAgger (Ross, Gordon
and Bagnell, AISTATS 2011) trains the student on the states its own actions lead to. In
round ``r`` the environments run with the teacher acting on a share ``beta_decay**r`` of
the steps and the student on the rest. Every step is labelled with the teacher's speed
scale (:attr:`twin.env.hri_env.HriEnv.teacher_scale`). The student is refitted on all the
labels gathered so far.

The student is a classifier of "the oracle would go" from the features. Its loss weighs
the teacher's pauses ``pause_weight`` times its goes, because a missed stop costs more than
a needless one. It is exported as the same tanh MLP that PPO's actor uses
(:func:`twin.env.actor.write_actor`). The last layer maps the logit to a speed scale of
``0.5 + output_gain * logit``, so ``learned:DIR`` goes when the student's go probability
is above one half and pauses below it, with a thin band of slowing between.

Training meets other people than evaluation, as with PPO: environment ``k`` runs the trials
of batch seed ``seeds.derive(seed, "learn", k)``.
"""

from __future__ import annotations

import multiprocessing
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from policies.features import N_FEATURES
from twin import seeds

#: The student's hidden layers (tanh), as PPO's actor.
HIDDEN = (64, 64)


@dataclass(frozen=True)
class DaggerConfig:
    """DAgger's settings (recorded in ``actor.json`` and ``training.json``).

    Attributes:
        teacher: the expert policy on the true pose.
        episodes_per_round: episodes each environment runs per round.
        beta_decay: round ``r`` lets the teacher act on a share ``beta_decay**r`` of steps.
        epochs: passes over all labels gathered so far, after each round.
        batch_size: minibatch size.
        learning_rate: Adam's step size.
        pause_weight: loss weight of a teacher's pause relative to a go.
        output_gain: the exported actor's scale per unit logit (see the module docstring).
    """

    teacher: str = "oracle"
    episodes_per_round: int = 2
    beta_decay: float = 0.5
    epochs: int = 8
    batch_size: int = 512
    learning_rate: float = 1e-3
    pause_weight: float = 8.0
    output_gain: float = 5.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


# --- the environment processes ----------------------------------------------------------

_RUNNER: Any = None  # one TrialRunner per worker process (its scene is built once)
_ENVS: dict[tuple, Any] = {}  # the worker's environments, by what they run


def _worker_env(scenario: str, batch_seed: int, checkpoint: str, ticks: int, teacher: str):
    """This worker's environment for one training stream. A pool hands a round's jobs to
    whichever worker is free, so a worker may run either stream from round to round: it
    keeps one environment per stream, all on its one runner."""
    global _RUNNER
    key = (scenario, batch_seed, checkpoint, ticks, teacher)
    if key not in _ENVS:
        from twin.env.hri_env import HriEnv
        from twin.hri.trial import TrialRunner

        if _RUNNER is None:
            _RUNNER = TrialRunner()
        _ENVS[key] = HriEnv(
            scenario, batch_seed, checkpoint, ticks, runner=_RUNNER, teacher=teacher
        )
    return _ENVS[key]


def _student(weights: tuple | None):
    """The student as a policy from (layers, mean, var); None before the first fit."""
    if weights is None:
        return None
    from policies.learned import Learned

    layers, mean, var = weights
    return Learned(layers=layers, obs_mean=mean, obs_var=var)


def collect(job: dict[str, Any]) -> dict[str, Any]:
    """One environment's share of a round: episodes run with the teacher on a share
    ``beta`` of steps and the student on the rest, every step labelled by the teacher.

    Args:
        job: ``scenario``, ``batch_seed``, ``checkpoint``, ``ticks_per_step``,
            ``teacher``, ``student`` ((layers, mean, var), or None for the teacher alone),
            ``beta``, ``rng_seed``, ``first_index`` (the stream's next trial index),
            ``episodes``, ``max_steps``.

    Returns:
        ``features`` (n, F) float32, ``labels`` (n,) teacher speed scales, ``episodes``
        (one dict per finished episode: ``return``, ``length``, ``outcome``, ``trial_id``),
        ``started`` (episodes begun, finished or not).
    """
    env = _worker_env(
        job["scenario"], job["batch_seed"], job["checkpoint"], job["ticks_per_step"], job["teacher"]
    )
    student = _student(job["student"])
    env.next_index = job["first_index"]  # the stream's people, never one twice
    rng = np.random.default_rng(job["rng_seed"])
    features: list[np.ndarray] = []
    labels: list[float] = []
    episodes: list[dict[str, Any]] = []
    steps = started = 0
    for _ in range(job["episodes"]):
        if steps >= job["max_steps"]:
            break
        ts = env.reset()
        started += 1
        ret, length = 0.0, 0
        while not ts.last() and steps < job["max_steps"]:
            f = ts.observation["features"]
            label = env.teacher_scale
            features.append(f)
            labels.append(label)
            if student is None or rng.random() < job["beta"]:
                action = label  # the teacher acts
            else:
                action = student.speed_scale(f)
            ts = env.step(np.array([action], np.float32))
            ret += float(ts.reward)
            length += 1
            steps += 1
        if ts.last() and env.last_result is not None:
            episodes.append(
                {
                    "return": ret,
                    "length": length,
                    "outcome": env.last_result.score.outcome,
                    "trial_id": env.last_result.config.trial_id,
                }
            )
    return {
        "features": np.asarray(features, np.float32).reshape(-1, N_FEATURES),
        "labels": np.asarray(labels, np.float32),
        "episodes": episodes,
        "started": started,
    }


# --- the driver -------------------------------------------------------------------------


def learn_dagger(
    out: Path,
    steps: int,
    seed: int,
    envs: int = 2,
    checkpoint: str = "default",
    ticks_per_step: int = 5,
    progress: bool = True,
    max_wall_s: float | None = None,
    config: DaggerConfig | None = None,
) -> dict[str, Any]:
    """Train a speed policy by DAgger on the oracle and write it to ``out``.

    Args:
        out: folder: ``actor.json`` + ``actor.safetensors`` (``--policy learned:DIR``),
            ``training.json`` (per-round and per-episode log), ``learning_curve.png``.
        steps: labelled environment steps (agent actions) in all.
        seed: seed of the network, the mixing draws and the training people.
        envs: environment processes (one per core).
        checkpoint: the estimator the environments run.
        ticks_per_step: control ticks per agent step.
        progress: show a progress bar.
        max_wall_s: start no round after this many wall seconds (the student as it stands
            is exported; the summary says so).
        config: DAgger's settings.

    Returns:
        The training summary (also in ``training.json``).
    """
    from tqdm import tqdm

    from twin.env.actor import write_actor
    from twin.env.learn import TRAIN_SCENARIOS, plot_curve
    from twin.io import atomic_write_json

    config = config if config is not None else DaggerConfig()
    seeds.check_seed(seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    batch_seeds = [seeds.derive(seed, "learn", k) % 2**31 for k in range(envs)]
    scenarios = [TRAIN_SCENARIOS[k % len(TRAIN_SCENARIOS)] for k in range(envs)]
    # Fork before torch trains here: the workers never touch the driver's torch threads.
    pool = multiprocessing.get_context("fork").Pool(envs)
    t0 = time.perf_counter()
    xs: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    episodes: list[dict[str, Any]] = []
    rounds: list[dict[str, Any]] = []
    first_index = [0] * envs  # each stream's next trial
    student: tuple | None = None
    net: Any = None
    stopped = False
    done = 0
    bar = tqdm(total=steps, desc="learn (dagger)", unit="step", disable=not progress)
    try:
        r = 0
        while done < steps:
            if max_wall_s is not None and time.perf_counter() - t0 > max_wall_s:
                stopped = True
                break
            beta = config.beta_decay**r
            left = steps - done  # shared so that the quotas sum to exactly what is left
            quotas = [left // envs + (k < left % envs) for k in range(envs)]
            jobs = [
                {
                    "scenario": scenarios[k],
                    "batch_seed": batch_seeds[k],
                    "checkpoint": checkpoint,
                    "ticks_per_step": ticks_per_step,
                    "teacher": config.teacher,
                    "student": student,
                    "beta": beta,
                    "rng_seed": seeds.derive(seed, "dagger", r, k),
                    "first_index": first_index[k],
                    "episodes": config.episodes_per_round,
                    "max_steps": quotas[k],
                }
                for k in range(envs)
            ]
            round_first = list(first_index)
            results = pool.map(collect, jobs)
            n_new = sum(len(res["labels"]) for res in results)
            for k, res in enumerate(results):  # map keeps the jobs' order
                first_index[k] += res["started"]
                xs.append(res["features"])
                ys.append(res["labels"])
                for ep in res["episodes"]:
                    episodes.append({"step": done + n_new, "round": r, **ep})
            done += n_new
            bar.update(n_new)
            x, y = np.concatenate(xs), np.concatenate(ys)
            net, mean, var, loss = _fit(net, x, y, config, seeds.derive(seed, "dagger_fit", r))
            student = (_export_layers(net, config.output_gain), mean, var)
            outcomes = [ep["outcome"] for ep in episodes if ep["round"] == r]
            rounds.append(
                {
                    "round": r,
                    "beta": beta,
                    "first_index": round_first,
                    "new_steps": n_new,
                    "labels": len(y),
                    "teacher_pause_share": round(float(np.mean(y < 0.5)), 4),
                    "loss": round(loss, 5),
                    "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
                    "wall_s": round(time.perf_counter() - t0, 1),
                }
            )
            r += 1
            if n_new == 0:
                break
    finally:
        bar.close()
        pool.terminate()
        pool.join()
    if student is None:
        raise RuntimeError("dagger: no round finished (raise --seconds or --steps)")
    wall_s = time.perf_counter() - t0
    summary: dict[str, Any] = {
        "algo": "dagger",
        "library": "torch",
        "steps": done,
        "seed": seed,
        "envs": envs,
        "train_batch_seeds": batch_seeds,
        "train_scenarios": scenarios,
        "checkpoint": checkpoint,
        "ticks_per_step": ticks_per_step,
        "dagger": config.as_dict(),
        "rounds": len(rounds),
        "episodes": len(episodes),
        "wall_s": round(wall_s, 1),
        "steps_asked": steps,
        "stopped_by_wall_limit": stopped,
    }
    layers, mean, var = student
    write_actor(out, layers, mean, var, summary)
    atomic_write_json(
        out / "training.json", {**summary, "round_log": rounds, "episode_log": episodes}
    )
    plot_curve(out / "learning_curve.png", episodes, summary)
    return summary


def _fit(
    net: Any, x: np.ndarray, y: np.ndarray, config: DaggerConfig, fit_seed: int
) -> tuple[Any, np.ndarray, np.ndarray, float]:
    """Refit the student (warm-started from ``net``) on all labels: weighted logistic loss
    of "the teacher goes". Returns the net, the features' mean and variance (the actor's
    normaliser) and the last epoch's mean loss."""
    import torch

    torch.manual_seed(fit_seed % 2**63)
    mean = x.mean(axis=0).astype(np.float64)
    var = x.var(axis=0).astype(np.float64)
    if net is None:
        sizes = (x.shape[1], *HIDDEN, 1)
        mods: list[Any] = []
        for i in range(len(sizes) - 1):
            mods.append(torch.nn.Linear(sizes[i], sizes[i + 1]))
            if i < len(sizes) - 2:
                mods.append(torch.nn.Tanh())
        net = torch.nn.Sequential(*mods)
    # The normaliser exactly as policies.learned.Learned applies it.
    xn = np.clip((x - mean) / np.sqrt(var + 1e-8), -10.0, 10.0)
    xt = torch.as_tensor(xn, dtype=torch.float32)
    go = torch.as_tensor(y >= 0.5, dtype=torch.float32)
    weight = torch.where(go > 0, 1.0, config.pause_weight)
    opt = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    gen = torch.Generator().manual_seed(fit_seed % 2**63)
    loss_fn = torch.nn.BCEWithLogitsLoss(reduction="none")
    last = 0.0
    for _ in range(config.epochs):
        order = torch.randperm(len(xt), generator=gen)
        total, count = 0.0, 0
        for i in range(0, len(xt), config.batch_size):
            idx = order[i : i + config.batch_size]
            logit = net(xt[idx]).squeeze(-1)
            loss = (loss_fn(logit, go[idx]) * weight[idx]).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
            count += len(idx)
        last = total / max(count, 1)
    return net, mean, var, last


def _export_layers(net: Any, gain: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The net's linear layers as (weight, bias) float64 arrays, the last one mapping the
    logit to the speed scale ``0.5 + gain * logit``."""
    import torch

    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    layers = [
        (m.weight.detach().numpy().astype(np.float64), m.bias.detach().numpy().astype(np.float64))
        for m in linears
    ]
    w, b = layers[-1]
    layers[-1] = (w * gain, b * gain + 0.5)
    return layers
