"""DAgger on the oracle: the teacher beside the agent decides as the oracle does in its own
trial, and ``twin learn --algo dagger`` writes an actor ``learned:DIR`` loads."""

from __future__ import annotations

import json

import numpy as np
import pytest

from policies import make_policy
from policies.base import Action, Decision
from policies.features import N_FEATURES
from policies.learned import Learned
from policies.speed_action import decision_scale, speed_decision
from twin.env.dagger import DaggerConfig, _export_layers, learn_dagger
from twin.env.hri_env import HriEnv
from twin.hri.batch import BatchSpec, run_batch
from twin.hri.trial import TrialRunner

BATCH_SEED = 11


def test_an_agent_that_copies_the_teacher_scores_as_the_oracle(tmp_path):
    """Acting each tick on the teacher's scale reproduces the oracle's own trial: the
    teacher sees the true arm along the same robot path, so its decisions are the oracle's."""
    runner = TrialRunner()
    [oracle] = run_batch(BatchSpec("blocking", 1, "oracle", BATCH_SEED), tmp_path, workers=1)
    env = HriEnv("blocking", seed=BATCH_SEED, ticks_per_step=1, runner=runner, teacher="oracle")
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.array([env.teacher_scale], np.float32))
    assert env.last_result is not None
    mine = env.last_result.summary()
    for key in ("outcome", "missed_ticks", "contacts", "task_completed", "time_paused_s"):
        assert mine[key] == oracle[key], key


def test_teacher_scale_needs_a_teacher():
    env = HriEnv("blocking", seed=0)
    with pytest.raises(RuntimeError, match="teacher"):
        _ = env.teacher_scale
    with pytest.raises(ValueError, match="true pose"):
        runner = TrialRunner()
        HriEnv("blocking", seed=0, runner=runner, teacher="pause_resume").reset()


def test_decision_scale_inverts_speed_decision():
    assert decision_scale(Decision.pause("x")) == 0.0
    assert decision_scale(Decision.go()) == 1.0
    assert decision_scale(Decision(Action.SLOW, 0.4, "x")) == pytest.approx(0.4)
    for s in (0.0, 0.3, 1.0):
        assert decision_scale(speed_decision(s)) == pytest.approx(s)


def test_exported_last_layer_thresholds_the_go_probability():
    import torch

    net = torch.nn.Sequential(torch.nn.Linear(N_FEATURES, 1))
    layers = _export_layers(net, gain=5.0)
    actor = Learned(layers=layers, obs_mean=np.zeros(N_FEATURES), obs_var=np.ones(N_FEATURES))
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.normal(size=N_FEATURES)
        logit = float(net(torch.as_tensor(x, dtype=torch.float32)).item())
        scale = actor.speed_scale(x)
        assert scale == pytest.approx(np.clip(0.5 + 5.0 * logit, 0, 1), abs=1e-5)
        assert (speed_decision(scale).action is Action.PAUSE) == (0.5 + 5.0 * logit < 0.05)


def test_learn_dagger_writes_a_loadable_actor_and_never_repeats_a_person(tmp_path):
    """Two streams over two rounds: the pool may hand a stream to either worker, and each
    stream still goes on to its next trial (the same person twice would be memorised)."""
    out = tmp_path / "dagger"
    config = DaggerConfig(episodes_per_round=1, epochs=2)
    # Round 0 finishes one episode per stream (~450 steps each); round 1 starts the next.
    summary = learn_dagger(out, steps=1100, seed=2, envs=2, progress=False, config=config)
    assert summary["algo"] == "dagger" and summary["steps"] == 1100 and summary["rounds"] == 2
    actor = make_policy(f"learned:{out}")
    assert isinstance(actor, Learned)
    assert 0.0 <= actor.speed_scale(np.zeros(N_FEATURES, np.float32)) <= 1.0
    record = json.loads((out / "actor.json").read_text())
    assert record["dagger"]["teacher"] == "oracle" and record["seed"] == 2
    training = json.loads((out / "training.json").read_text())
    round0, round1 = training["round_log"]
    assert round0["beta"] == 1.0 and round1["beta"] == 0.5
    assert round1["labels"] == 1100
    assert 0.0 <= round0["teacher_pause_share"] <= 1.0
    assert round0["first_index"] == [0, 0] and round1["first_index"] == [1, 1]
    ids = [ep["trial_id"] for ep in training["episode_log"]]
    assert len(ids) >= 2 and len(set(ids)) == len(ids)
    assert (out / "learning_curve.png").stat().st_size > 1000
