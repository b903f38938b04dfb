"""``HriEnv``: the HRI trial as a ``dm_env.Environment``.

There is no second loop: an episode is one :class:`twin.hri.trial.TrialEpisode` (the same
scene, scenario motions, worn device, streaming estimator, fail-safe, ground truth and
scoring as ``twin trials run``), stepped with the agent's action as the path-speed scale
(:class:`policies.speed_action.ExternalSpeed`). Episode ``i`` of an environment seeded
``S`` is trial ``i`` of ``twin trials run --scenario X --seed S``: a learned policy meets
the same people, and a finished episode's :attr:`HriEnv.last_result` is that trial's result.

Timing: the agent acts every ``ticks_per_step`` control ticks (100 Hz ticks; 5 gives a
20 Hz agent); the pre-roll (the estimator filling its window, the robot held) runs inside
:meth:`HriEnv.reset`. The observation of each step is the one a policy would see at the
next tick (the stream read, the estimate taken), so the action meets it without delay, as
``--policy learned:DIR`` does in a trial.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import dm_env
import numpy as np
from dm_env import specs

from policies import make_policy
from policies.features import FEATURE_BOUND, N_FEATURES, observation_features
from policies.speed_action import ExternalSpeed, decision_scale
from twin.env.reward import RewardConfig, tick_reward
from twin.frames import ADC_MAX_COUNT, N_CHANNELS
from twin.hri.batch import trial_seed
from twin.hri.scenarios import SCENARIOS
from twin.hri.sensing import estimate_stream_for
from twin.hri.trial import TrialConfig, TrialEpisode, TrialResult, TrialRunner
from twin.scene.workstation import CONTROL_DT_S

#: The raw-window option's length (samples), the shipped estimator's window.
RAW_WINDOW = 128


class HriEnv(dm_env.Environment):
    """The pick-and-place trial with the simulated person wearing the FMG device.

    Args:
        scenario: ``blocking`` or ``natural`` (as ``twin trials run --scenario``).
        seed: the batch seed: episode ``i`` is that batch's trial ``i``.
        checkpoint: the estimator (a folder or a shipped name).
        ticks_per_step: control ticks per agent step.
        raw_window: also observe the latest 128 x 32 FSR counts (``fsr_window``).
        reward: the reward weights.
        first_index: the first episode's trial index.
        runner: a trial runner to reuse (its workstation is built once, ~seconds).
        teacher: a policy on the true pose (``oracle``) that decides beside the agent at
            every tick; :attr:`teacher_scale` is its action for the current observation
            (an expert to imitate; it never steers the robot, and the agent never sees it).
    """

    def __init__(
        self,
        scenario: str = "blocking",
        seed: int = 0,
        checkpoint: str = "default",
        ticks_per_step: int = 5,
        raw_window: bool = False,
        reward: RewardConfig | None = None,
        first_index: int = 0,
        runner: TrialRunner | None = None,
        teacher: str | None = None,
    ) -> None:
        if scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {scenario!r}; choose one of {sorted(SCENARIOS)}")
        if ticks_per_step < 1:
            raise ValueError(f"ticks_per_step must be >= 1, got {ticks_per_step}")
        self.scenario = scenario
        self.seed = int(seed)
        self.checkpoint = checkpoint
        self.ticks_per_step = int(ticks_per_step)
        self.raw_window = raw_window
        self.reward_config = reward if reward is not None else RewardConfig()
        self.next_index = int(first_index)
        self.runner = runner if runner is not None else TrialRunner()
        self.policy = ExternalSpeed()
        self.teacher = None if teacher is None else make_policy(teacher)
        self._episode: TrialEpisode | None = None
        self._window: deque[np.ndarray] = deque(maxlen=RAW_WINDOW)
        self._last_obs: dict[str, np.ndarray] | None = None
        self._physics: Any = None
        #: The result of the last finished episode (as ``twin trials run`` scores it).
        self.last_result: TrialResult | None = None
        #: The trial the current episode runs.
        self.config: TrialConfig | None = None

    # --- dm_env.Environment ---------------------------------------------------------------

    def reset(self) -> dm_env.TimeStep:
        """Start the next trial (index :attr:`next_index`), run its pre-roll, observe."""
        self._close_episode()
        index = self.next_index
        self.next_index += 1
        self.config = TrialConfig(
            self.scenario, index, trial_seed(self.seed, self.scenario, index), "external"
        )
        motion, description = self.runner.motion_for(self.config)
        stream = estimate_stream_for(motion, self.config.seed, self.checkpoint)
        self.policy.reset()
        self._window.clear()
        self._episode = self.runner.start(
            self.config, motion, stream, self.policy, description, self.teacher
        )
        while self._episode.in_preroll:
            self._sense()
            self._episode.act()
        self._sense()
        return dm_env.restart(self._observe())

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        """Apply the path-speed scale for ``ticks_per_step`` ticks (a finished episode
        starts the next, as dm_env asks)."""
        episode = self._episode
        if episode is None:
            return self.reset()
        scale = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        self.policy.scale = scale if np.isfinite(scale) else 0.0
        reward = 0.0
        duration = episode.task.path.duration_s
        for k in range(self.ticks_per_step):
            s_before = episode.task.s
            episode.act()
            tick = episode.n_ticks - 1
            truth = episode.tick_truth(tick)
            reward += tick_reward(
                self.reward_config,
                (episode.task.s - s_before) / duration,
                truth.clearance_now_m,
                truth.clearance_ahead_m,
                truth.path_speed,
                truth.contacts,
                CONTROL_DT_S,
            )
            if episode.done:
                break
            if k < self.ticks_per_step - 1:
                self._sense()
        if not episode.done:
            self._sense()
            return dm_env.transition(reward, self._observe())
        self.last_result = episode.finish()
        completed = self.last_result.task_completed
        self._close_episode()
        obs = self._last_obs  # the last step's observation stands at the end
        assert obs is not None  # reset() always observes
        if completed:
            return dm_env.termination(reward, obs)
        return dm_env.truncation(reward, obs)  # the trial's time ran out

    def observation_spec(self) -> dict[str, specs.Array]:
        out: dict[str, specs.Array] = {
            "features": specs.BoundedArray(
                (N_FEATURES,), np.float32, -FEATURE_BOUND, FEATURE_BOUND, "features"
            ),
        }
        if self.raw_window:
            out["fsr_window"] = specs.BoundedArray(
                (RAW_WINDOW, N_CHANNELS), np.float32, 0.0, float(ADC_MAX_COUNT), "fsr_window"
            )
        return out

    def action_spec(self) -> specs.BoundedArray:
        return specs.BoundedArray((1,), np.float32, 0.0, 1.0, name="path_speed_scale")

    def close(self) -> None:
        self._close_episode()

    # --- for viewers and users ---------------------------------------------------------

    @property
    def teacher_scale(self) -> float:
        """The teacher's path-speed scale for the current observation: 0 pause, 1 go, the
        scale when it slows.

        Raises:
            RuntimeError: no teacher, or no episode running.
        """
        episode = self._episode
        if self.teacher is None or episode is None or episode.teacher_decision is None:
            raise RuntimeError("teacher_scale needs a teacher and a running episode")
        return decision_scale(episode.teacher_decision)

    @property
    def physics(self):
        """The scene as a ``dm_control.mujoco.Physics`` at the current state (for
        ``dm_control.viewer.launch(env, policy=...)``); synchronised on each access."""
        from dm_control.mujoco import Physics, wrapper

        ws = self.runner.ws
        if self._physics is None:
            self._physics = Physics.from_model(wrapper.MjModel(ws.model))
        d, p = ws.data, self._physics.data
        p.qpos[:] = d.qpos
        p.qvel[:] = d.qvel
        p.mocap_pos[:] = d.mocap_pos
        p.mocap_quat[:] = d.mocap_quat
        p.time = d.time
        self._physics.forward()
        return self._physics

    # --- internals ---------------------------------------------------------------------

    def _sense(self) -> None:
        assert self._episode is not None
        self._episode.sense()
        counts = self._episode.latest_counts
        if self.raw_window and counts is not None:
            self._window.append(np.asarray(counts, dtype=np.float32))

    def _observe(self) -> dict[str, np.ndarray]:
        assert self._episode is not None
        obs = {"features": observation_features(self._episode.observation())}
        if self.raw_window:
            window = np.zeros((RAW_WINDOW, N_CHANNELS), np.float32)
            if self._window:
                rows = np.asarray(self._window)
                window[-len(rows) :] = rows
            obs["fsr_window"] = window
        self._last_obs = obs
        return obs

    def _close_episode(self) -> None:
        if self._episode is not None:
            self._episode.close()
            self._episode = None
