"""The learning environment over the trial loop: dm_env and Gymnasium agree with
``twin trials run`` on the same seeds, the checker passes, the actor format holds."""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import twin.env  # noqa: F401  (registers twin/Hri-v0)
from policies import make_policy, policy_label
from policies.features import FEATURES, N_FEATURES
from policies.learned import ACTOR_WEIGHTS, Learned
from policies.speed_action import GO_ABOVE, PAUSE_BELOW, speed_decision
from twin.env.actor import write_actor
from twin.env.gym_env import GymHriEnv
from twin.env.hri_env import RAW_WINDOW, HriEnv
from twin.env.reward import RewardConfig, tick_reward
from twin.hri.batch import BatchSpec, run_batch
from twin.hri.trial import TrialRunner

#: The compared facts of a trial (wall time and the policy's name differ by design).
FACTS = ("outcome", "stop_needed", "hazard_s", "missed_ticks", "spurious_stop_s", "contacts")
FACTS += ("min_true_distance_mm", "time_paused_s", "task_completed", "completion_time_s")
BATCH_SEED = 5


@pytest.fixture(scope="module")
def runner() -> TrialRunner:
    return TrialRunner()


@pytest.fixture(scope="module")
def actor_dir(tmp_path_factory):
    """A fixed actor: a linear rule on the clearance ahead (pause within ~0.21 m, full speed
    beyond ~0.44 m), in the format ``twin learn`` writes."""
    folder = tmp_path_factory.mktemp("actor")
    w = np.zeros((1, N_FEATURES))
    w[0, FEATURES.index("clearance_ahead_m")] = 4.0
    b = np.array([-0.8])
    write_actor(folder, [(w, b)], np.zeros(N_FEATURES), np.ones(N_FEATURES), {"algo": "fixed"})
    return folder


@pytest.fixture(scope="module")
def batch(actor_dir, tmp_path_factory):
    """Three trials as ``twin trials run --policy learned:DIR --seed 5`` runs them."""
    out = tmp_path_factory.mktemp("batch")
    rows = run_batch(BatchSpec("blocking", 3, f"learned:{actor_dir}", BATCH_SEED), out, workers=1)
    return sorted(rows, key=lambda r: r["index"])


def _facts(summary: dict) -> dict:
    return {k: summary[k] for k in FACTS}


def test_dm_env_episodes_match_the_trials(runner, actor_dir, batch):
    actor = Learned.load(actor_dir)
    env = HriEnv("blocking", seed=BATCH_SEED, ticks_per_step=1, runner=runner)
    for expected in batch:
        ts = env.reset()
        assert ts.first()
        while not ts.last():
            ts = env.step(np.array([actor.speed_scale(ts.observation["features"])]))
        assert env.last_result is not None
        assert _facts(env.last_result.summary()) == _facts(expected)
    assert {r["outcome"] for r in batch} <= {"success", "missed_stop", "unnecessary_stop"}


def test_gymnasium_episodes_match_the_trials(actor_dir, batch):
    actor = Learned.load(actor_dir)
    env = gymnasium.make("twin/Hri-v0", scenario="blocking", ticks_per_step=1)
    outcomes = []
    for i, expected in enumerate(batch):
        obs, info = env.reset(seed=BATCH_SEED) if i == 0 else env.reset()
        assert info["trial_id"].endswith(f"{expected['index']:04d}")
        done = False
        while not done:
            action = np.array([actor.speed_scale(obs)], np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        outcomes.append(info["outcome"])
    assert outcomes == [r["outcome"] for r in batch]
    env.close()


def test_gymnasium_checker_passes(runner):
    env = GymHriEnv("natural", seed=3)
    env.hri.runner = runner
    check_env(env, skip_render_check=True)
    env.close()


def test_specs_the_raw_window_and_the_physics(runner):
    env = HriEnv("natural", seed=2, raw_window=True, runner=runner)
    spec = env.observation_spec()
    assert spec["features"].shape == (N_FEATURES,)
    assert spec["fsr_window"].shape == (RAW_WINDOW, 32)
    assert env.action_spec().minimum == 0.0 and env.action_spec().maximum == 1.0
    ts = env.reset()
    for key, s in spec.items():
        s.validate(ts.observation[key])
    ts = env.step(np.array([0.5]))
    window = ts.observation["fsr_window"]
    # The pre-roll filled the window with the frames the estimator read.
    assert (window.sum(axis=1) > 0).all()
    np.testing.assert_array_equal(window[-1], env._episode.latest_counts)
    np.testing.assert_array_equal(env.physics.data.qpos, runner.ws.data.qpos)
    env.close()


def test_reward_pays_progress_and_charges_what_scoring_counts():
    cfg = RewardConfig()
    far, near = 1.0, 0.05
    assert tick_reward(cfg, 0.01, far, far, 1.0, 0, 0.01) == pytest.approx(0.1)
    assert tick_reward(cfg, 0.01, near, near, 1.0, 0, 0.01) == pytest.approx(0.1 - 2.0)
    assert tick_reward(cfg, 0.01, near, near, 1.0, 1, 0.01) == pytest.approx(0.1 - 2.0 - 5.0)
    # Standing still: free when the arm is near, charged when it is clearly away.
    assert tick_reward(cfg, 0.0, near, near, 0.0, 0, 0.01) == 0.0
    assert tick_reward(cfg, 0.0, far, far, 0.0, 0, 0.01) == pytest.approx(-0.01)


def test_speed_decisions():
    assert speed_decision(0.0).action == "pause"
    assert speed_decision(PAUSE_BELOW / 2).action == "pause"
    assert speed_decision(float("nan")).action == "pause"
    assert speed_decision(0.5).action == "slow" and speed_decision(0.5).speed_scale == 0.5
    assert speed_decision((1 + GO_ABOVE) / 2).action == "go"
    assert speed_decision(7.0).action == "go"


def test_actor_files_are_checked(actor_dir, tmp_path):
    actor = make_policy(f"learned:{actor_dir}")
    assert isinstance(actor, Learned)
    x = np.zeros(N_FEATURES, np.float32)
    x[FEATURES.index("clearance_ahead_m")] = 0.1
    assert actor.speed_scale(x) == 0.0
    x[FEATURES.index("clearance_ahead_m")] = 1.0
    assert actor.speed_scale(x) == 1.0
    # Tampered weights: the recorded sha256 no longer matches.
    bad = tmp_path / "tampered"
    bad.mkdir()
    for f in actor_dir.iterdir():
        (bad / f.name).write_bytes(f.read_bytes())
    raw = bytearray((bad / ACTOR_WEIGHTS).read_bytes())
    raw[-1] ^= 0xFF
    (bad / ACTOR_WEIGHTS).write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="sha256"):
        make_policy(f"learned:{bad}")
    # Another feature list: refused by name.
    meta = json.loads((actor_dir / "actor.json").read_text())
    (bad / ACTOR_WEIGHTS).write_bytes((actor_dir / ACTOR_WEIGHTS).read_bytes())
    (bad / "actor.json").write_text(json.dumps({**meta, "features": ["x"]}))
    with pytest.raises(ValueError, match="other features"):
        make_policy(f"learned:{bad}")
    with pytest.raises(ValueError, match="no such file"):
        make_policy(f"learned:{tmp_path / 'missing'}")
    with pytest.raises(ValueError, match="folder"):
        make_policy("learned:")


def test_policy_labels_are_file_safe():
    assert policy_label("pause_resume") == "pause_resume"
    assert policy_label("learned:runs/ppo 1") == "learned-ppo_1"
    assert policy_label("learned:../../etc/..") == "learned-actor"
    assert "/" not in policy_label("learned:a/b/../c")


def test_twin_learn_writes_a_loadable_actor_and_its_curve(tmp_path):
    from twin.env.learn import learn, read_training

    out = tmp_path / "ppo"
    summary = learn(out, steps=64, seed=3, envs=1, progress=False)
    assert summary["steps"] >= 64 and summary["seed"] == 3
    actor = make_policy(f"learned:{out}")
    assert isinstance(actor, Learned)
    x = np.zeros(N_FEATURES, np.float32)
    assert 0.0 <= actor.speed_scale(x) <= 1.0
    record = json.loads((out / "actor.json").read_text())
    assert record["algo"] == "ppo" and record["reward"] == RewardConfig().as_dict()
    assert (out / "learning_curve.png").stat().st_size > 1000
    assert read_training(out)["train_batch_seeds"] == summary["train_batch_seeds"]
