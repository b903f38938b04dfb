"""The trial loop: human motion + robot task + sensor stream + estimator + policy.

Timing: decisions at 100 Hz (one control tick per FSR frame), physics at 500 Hz. A trial
starts with a pre-roll (``PREROLL_S``) in which the robot waits at the start of its path
while the streaming estimator fills its window; scoring covers the ticks after it.

Fail-safe: :func:`twin.hri.control.fail_safe`, the one hardware-in-the-loop replay uses: for
a policy that uses the estimate, a stall or an invalid frame, a missing or a non-finite
estimate pauses the robot, whatever the policy says.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from policies import Decision, Observation, Policy, make_policy, policy_label
from policies.geometry import (
    ARM_RADII_M,
    ROBOT_RADIUS_M,
    ArmPoints,
    RobotSweep,
    arm_capsules,
    segment_distances,
)
from twin.body.motion import ArmMotion
from twin.estimation.blas import single_blas_thread
from twin.fmg.layout import attach_fmg_device
from twin.frames import N_CHANNELS
from twin.hri.control import apply_decision, decide, hand_speed_for, observe
from twin.hri.scenarios import PREROLL_S, scenario_motion
from twin.hri.scoring import GT_HORIZON_S, TrialScore, estimate_rmse_mm, score_trial
from twin.scene.sim import WorkstationSim
from twin.scene.task import PickAndPlaceTask
from twin.scene.workstation import CONTROL_DT_S, Workstation

#: A trial ends when the path is done, or this long after the pre-roll.
MAX_TRIAL_S = 30.0


#: The facts behind a trial's outcome, in its summary after ``outcome`` (reports show them).
SUMMARY_FACTS: tuple[str, ...] = (
    "stop_needed",
    "hazard_s",
    "missed_ticks",
    "spurious_stop_s",
    "contacts",
    "moving_contacts",
    "min_true_distance_mm",
    "time_paused_s",
    "task_completed",
    "completion_time_s",
)


@dataclass(frozen=True)
class ArmEstimate:
    """One estimate of the arm relative to the shoulder (torso axes = world axes), with the
    radii (m) of its calibrated elbow and wrist regions (None: the estimator has none)."""

    elbow_rel_shoulder_m: np.ndarray
    wrist_rel_shoulder_m: np.ndarray
    region_m: np.ndarray | None = None


class EstimateStream(Protocol):
    """Per-tick sensor + estimator output for one trial (FMG-driven policies).

    ``next()`` is called once per control tick, pre-roll included, and returns the estimate
    (None until the estimator has a full window), whether the stream is healthy (False on a
    stall or an invalid frame), and the raw counts of the frame (for recordings).
    """

    wrist_error_m: float

    def next(self) -> tuple[ArmEstimate | None, bool, np.ndarray | None]: ...


@dataclass(frozen=True)
class TrialConfig:
    """Everything that determines one trial.

    Attributes:
        scenario: ``blocking`` or ``natural`` (or a label for a given motion).
        index: trial number within its batch.
        seed: the trial's seed (motion, donning, sensor noise).
        policy: policy name (pause_resume, ssm, oracle, none, ..., or learned:DIR).
        mocap_dir: ``mocap`` scenario: the folder of recordings whose takes the trials
            play in turn (``--mocap DIR``); None: the shipped sets.
    """

    scenario: str
    index: int
    seed: int
    policy: str
    mocap_dir: str | None = None

    @property
    def trial_id(self) -> str:
        return f"{self.scenario}-{policy_label(self.policy)}-{self.index:04d}"


#: The stages a trial's wall time is split into (``TrialResult.stage_s``).
STAGES = ("physics", "control", "device", "estimator", "policy", "ground_truth", "recording")


@dataclass
class TrialLog:
    """Per-tick record of a trial (all ticks, pre-roll included): one row per tick, except
    ``fsr_counts`` (one row per tick that brought a frame, the tick in ``fsr_tick``)."""

    t_s: np.ndarray
    in_preroll: np.ndarray
    path_speed: np.ndarray
    action: np.ndarray
    reason: np.ndarray
    sensor_ok: np.ndarray
    true_clearance_now_m: np.ndarray
    true_clearance_ahead_m: np.ndarray
    mesh_distance_m: np.ndarray
    contacts: np.ndarray
    true_elbow_m: np.ndarray
    true_wrist_m: np.ndarray
    est_elbow_m: np.ndarray
    est_wrist_m: np.ndarray
    fsr_counts: np.ndarray
    fsr_tick: np.ndarray
    qpos: np.ndarray

    def arrays(self) -> dict[str, np.ndarray]:
        """The log as arrays (one row per tick); empty ones are left out. (A field set to a
        list of rows, as an edited copy may hold, comes out as an array too.)"""
        return {k: np.asarray(v) for k, v in self.__dict__.items() if len(v)}


@dataclass
class TrialResult:
    """A finished trial: its configuration, score, timing and log."""

    config: TrialConfig
    score: TrialScore
    description: str
    task_completed: bool
    completion_time_s: float | None
    wall_time_s: float
    log: TrialLog
    #: Wall seconds per stage of :data:`STAGES` spent inside :meth:`TrialRunner.run` (the
    #: device's frames computed before it and the recording after it are the caller's).
    stage_s: dict[str, float] = field(default_factory=dict)

    def estimate_rmse_mm(self) -> dict[str, float | None]:
        """The estimator's error in this trial (:func:`twin.hri.scoring.estimate_rmse_mm`)."""
        log = self.log  # an edited copy may hold lists of rows

        def rows(v: object) -> np.ndarray:
            return np.asarray(v, dtype=float)

        return estimate_rmse_mm(
            ~np.asarray(log.in_preroll, dtype=bool),
            rows(log.true_elbow_m),
            rows(log.true_wrist_m),
            rows(log.est_elbow_m),
            rows(log.est_wrist_m),
            rows(log.true_clearance_now_m),
        )

    def summary(self) -> dict:
        c = self.config
        return {
            "trial_id": c.trial_id,
            "scenario": c.scenario,
            "index": c.index,
            "seed": c.seed,
            "policy": c.policy,
            "description": self.description,
            **self.score.as_dict(),
            "task_completed": self.task_completed,
            "completion_time_s": None
            if self.completion_time_s is None
            else round(self.completion_time_s, 2),
            **self.estimate_rmse_mm(),
            "wall_time_s": round(self.wall_time_s, 3),
        }


def hold_until(motion: ArmMotion, end_s: float) -> ArmMotion:
    """``motion`` extended to ``end_s`` by holding its last pose (same rate)."""
    if motion.t_s[-1] >= end_s - 1e-9:
        return motion
    dt = float(motion.t_s[1] - motion.t_s[0])
    extra = np.arange(motion.t_s[-1] + dt, end_s + 1e-9, dt)
    return ArmMotion(
        np.concatenate([motion.t_s, extra]),
        np.concatenate([motion.arm_q_rad, np.repeat(motion.arm_q_rad[-1:], len(extra), axis=0)]),
        np.concatenate([motion.co_contraction, np.full(len(extra), motion.co_contraction[-1])]),
        motion.source,
    )


#: The pre-roll's decision, the same every tick.
_PREROLL_DECISION = Decision.pause("pre-roll: estimator filling its window")


class TrialRunner:
    """Runs trials on one workstation (built once; a batch worker keeps one).

    Args:
        ws: a workstation, the lean kinematic-human variant unless given.
    """

    def __init__(self, ws: Workstation | None = None) -> None:
        self.ws = (
            ws if ws is not None else Workstation(muscles=False, attachments=(attach_fmg_device,))
        )
        self.task = PickAndPlaceTask(self.ws)
        self.sweep = RobotSweep(self.ws, self.task)
        self.nominal_shoulder_m = self.ws.shoulder_pos()  # the torso is known and fixed
        path = self.task.path
        transit = next(i for i, w in enumerate(self.task.waypoints) if w.name == "above place")
        # When the robot crosses in front of the user: the start of its transit segment.
        self.path_cross_time_s = float(path.seg_start[path.seg_index.index(transit - 1)])

    def motion_for(self, config: TrialConfig) -> tuple[ArmMotion, str]:
        """The scenario's human motion for a trial, held at its last pose to the longest
        trial so that the worn device has frames for every tick."""
        made = scenario_motion(
            self.ws,
            config.scenario,
            config.seed,
            self.path_cross_time_s,
            config.mocap_dir,
            config.index,
        )
        return hold_until(made.motion, PREROLL_S + MAX_TRIAL_S), made.description

    def run(
        self,
        config: TrialConfig,
        motion: ArmMotion | None = None,
        estimates: EstimateStream | None = None,
        policy: Policy | None = None,
        description: str = "",
    ) -> TrialResult:
        """Run one trial to its end.

        Args:
            config: the trial.
            motion: the human motion (with its pre-roll); from the scenario when None.
            estimates: sensor + estimator stream; required by policies that use the estimate.
            policy: a policy object; ``make_policy(config.policy)`` when None.
            description: what the motion is, for reports.
        """
        episode = self.start(config, motion, estimates, policy, description)
        try:
            while not episode.done:
                episode.step()
            return episode.finish()
        finally:
            episode.close()

    def start(
        self,
        config: TrialConfig,
        motion: ArmMotion | None = None,
        estimates: EstimateStream | None = None,
        policy: Policy | None = None,
        description: str = "",
        teacher: Policy | None = None,
    ) -> TrialEpisode:
        """A trial at its first tick, to be stepped (:class:`TrialEpisode`); arguments as
        :meth:`run`'s, and ``teacher`` as the episode's."""
        return TrialEpisode(self, config, motion, estimates, policy, description, teacher)


@dataclass(frozen=True)
class TickTruth:
    """The ground truth after one tick (:meth:`TrialEpisode.tick_truth`)."""

    clearance_now_m: float
    clearance_ahead_m: float
    contacts: int
    path_speed: float


class TrialEpisode:
    """One trial, stepped one control tick at a time: what :meth:`TrialRunner.run` drives
    to the end, and what a learning environment (:mod:`twin.env`) steps with its actions.

    Each :meth:`step` reads the sensor stream, lets the policy decide under the fail-safe,
    applies the decision and advances the physics, and logs the tick; :meth:`finish`
    computes the ground truth that does not steer the robot for all ticks at once and scores
    the trial. The BLAS/torch libraries run on one thread from construction to
    :meth:`close` (entered per estimate, the switch itself cost more than the estimator's
    matmuls).

    Args:
        runner: the workstation, task and robot sweep the trial runs on.
        config, motion, estimates, policy, description: as :meth:`TrialRunner.run`'s.
    """

    def __init__(
        self,
        runner: TrialRunner,
        config: TrialConfig,
        motion: ArmMotion | None = None,
        estimates: EstimateStream | None = None,
        policy: Policy | None = None,
        description: str = "",
        teacher: Policy | None = None,
    ) -> None:
        self._t0 = time.perf_counter()
        if motion is None:
            motion, description = runner.motion_for(config)
        policy = policy if policy is not None else make_policy(config.policy)
        policy.reset()
        if policy.uses_estimate and estimates is None:
            raise ValueError(f"policy {policy.name!r} needs an estimate stream")
        self.runner = runner
        self.config = config
        self.description = description
        self.policy = policy
        self.estimates = estimates
        ws = runner.ws
        self.task = PickAndPlaceTask(ws, runner.task.waypoints, q_waypoints=runner.task.q_waypoints)
        self.task.sdot = 0.0
        self.task.pause()
        self.sim = WorkstationSim(ws, self.task, motion)
        self.n_preroll = round(PREROLL_S / CONTROL_DT_S)
        self.max_ticks = self.n_preroll + round(MAX_TRIAL_S / CONTROL_DT_S)
        self.sim.plan_ticks(self.max_ticks)
        m = self.max_ticks
        # The per-tick log, preallocated; the ground truth that does not steer the robot
        # (capsule clearances) is computed from it in finish(), for all ticks at once.
        self._t_log = np.empty(m)
        self._s_log = np.empty(m)
        self._speed_log = np.empty(m)
        self._sensor_log = np.empty(m, bool)
        self._mesh_log = np.empty(m)
        self._contacts_log = np.empty(m, np.int64)
        self._arm_log = np.empty((m, 3, 3))  # shoulder, elbow, wrist after the tick
        self._est_log = np.full((m, 2, 3), np.nan)
        self._qpos_log = np.empty((m, ws.model.nq))
        self._actions: list[str] = []
        self._reasons: list[str] = []
        self._fsr_rows: list[np.ndarray] = []
        self._fsr_ticks: list[int] = []
        self._body_ids = [ws.shoulder_body_id, ws.elbow_body_id, ws.wrist_body_id]
        self._shoulder = runner.nominal_shoulder_m
        self._stage = dict.fromkeys(("stream", "policy", "control", "physics", "truth"), 0.0)
        self.completion_s: float | None = None
        #: Ticks run so far.
        self.n_ticks = 0
        # The arm after the previous tick (the state each decision sees).
        self._arm_now = ws.data.xpos[self._body_ids]
        self._hand_speed = hand_speed_for(policy)
        self._truth_region = np.zeros(2)  # the true pose has no uncertainty
        #: The latest tick's estimate (None: none yet), stream health and decision.
        self.estimate: ArmEstimate | None = None
        self.sensor_ok = True
        self.decision: Decision = _PREROLL_DECISION
        self._sensed = False
        self._counts: np.ndarray | None = None
        self._arm: ArmPoints | None = None
        self._region: np.ndarray | None = None
        self._error_m = 0.0
        self._speed_mps = 0.0
        #: A policy on the true pose that decides beside the acting one (an expert to
        #: imitate, :mod:`twin.env.dagger`); its decision never steers the robot.
        self.teacher = teacher
        if teacher is not None:
            if not teacher.uses_ground_truth:
                raise ValueError(f"teacher {teacher.name!r} must decide on the true pose")
            teacher.reset()
        self._teacher_hand_speed = hand_speed_for(teacher) if teacher is not None else None
        #: The teacher's decision at the latest sensed tick (None: no teacher, or pre-roll).
        self.teacher_decision: Decision | None = None
        self._blas = contextlib.ExitStack()
        self._blas.enter_context(single_blas_thread())

    @property
    def done(self) -> bool:
        """The path is done or the trial's time is up."""
        return self.task.done or self.n_ticks >= self.max_ticks

    @property
    def in_preroll(self) -> bool:
        """The next tick is in the pre-roll (the robot waits while the window fills)."""
        return self.n_ticks < self.n_preroll

    def step(self) -> Decision:
        """Run one control tick (:meth:`sense`, then :meth:`act`); the decision applied."""
        self.sense()
        return self.act()

    def sense(self) -> None:
        """The first half of a tick: read the stream and take in what the policy will see
        (:meth:`observation` builds it; :meth:`act` decides on it)."""
        if self.done:
            raise RuntimeError(f"trial {self.config.trial_id} is over")
        if self._sensed:
            raise RuntimeError("sense() twice without act(): a tick reads the stream once")
        c0 = time.perf_counter()
        est, sensor_ok, counts = (
            (None, True, None) if self.estimates is None else self.estimates.next()
        )
        c1 = time.perf_counter()
        policy, sim, shoulder = self.policy, self.sim, self._shoulder
        est_arm = None
        if est is not None:
            est_arm = ArmPoints(
                shoulder, shoulder + est.elbow_rel_shoulder_m, shoulder + est.wrist_rel_shoulder_m
            )
        if policy.uses_ground_truth:
            arm_now = self._arm_now
            self._arm = ArmPoints(arm_now[0], arm_now[1], arm_now[2])
            self._region = self._truth_region
            self._error_m = 0.0
        else:
            self._arm = est_arm
            self._region = getattr(est, "region_m", None)
            self._error_m = 0.0 if self.estimates is None else self.estimates.wrist_error_m
        wrist = self._arm.wrist_m if self._arm is not None else None
        self._speed_mps = self._hand_speed.update(sim.t_s, wrist)
        if self.teacher is not None:
            self.teacher_decision = self._teach()
        self.estimate, self.sensor_ok, self._counts = est, sensor_ok, counts
        self._sensed = True
        self._stage["stream"] += c1 - c0
        self._stage["policy"] += time.perf_counter() - c1

    def _teach(self) -> Decision | None:
        """The teacher's decision on the true arm at this tick (None in the pre-roll, where
        the robot is held whatever anyone decides)."""
        assert self.teacher is not None and self._teacher_hand_speed is not None
        arm_now, sim = self._arm_now, self.sim
        speed = self._teacher_hand_speed.update(sim.t_s, arm_now[2])
        if self.in_preroll:
            return None
        decision, _ = decide(
            self.teacher,
            self.runner.sweep,
            self.task,
            sim.t_s,
            ArmPoints(arm_now[0], arm_now[1], arm_now[2]),
            0.0,
            True,
            True,
            self._truth_region,
            speed,
            self._teacher_hand_speed.velocity_mps,
        )
        return decision

    def observation(self) -> Observation:
        """What the policy sees at this tick (after :meth:`sense`), whether or not the
        fail-safe lets it decide."""
        if not self._sensed:
            raise RuntimeError("observation() before sense()")
        return observe(
            self.policy,
            self.runner.sweep,
            self.task,
            self.sim.t_s,
            self._arm,
            self._error_m,
            self.sensor_ok,
            self._region,
            self._speed_mps,
            self._hand_speed.velocity_mps,
        )

    def act(self) -> Decision:
        """The second half of a tick: decide (the pre-roll's pause, or the policy under the
        fail-safe), apply it, advance the physics and log the tick."""
        if not self._sensed:
            raise RuntimeError("act() before sense()")
        clock = time.perf_counter
        sim, task, policy, shoulder = self.sim, self.task, self.policy, self._shoulder
        tick = self.n_ticks
        est, sensor_ok, counts = self.estimate, self.sensor_ok, self._counts
        c1 = clock()
        if tick < self.n_preroll:
            decision = _PREROLL_DECISION
        else:
            decision, _ = decide(
                policy,
                self.runner.sweep,
                task,
                sim.t_s,
                self._arm,
                self._error_m,
                sensor_ok,
                True,
                self._region,
                self._speed_mps,
                self._hand_speed.velocity_mps,
            )
        c2 = clock()
        apply_decision(task, decision)
        sim.command()
        c3 = clock()
        sim.advance()
        c4 = clock()
        d = self.runner.ws.data
        self._mesh_log[tick] = sim.clearance.minimum_distance_m(d)
        self._contacts_log[tick] = sim.contact_count()
        self._arm_now = d.xpos[self._body_ids]
        self._arm_log[tick] = self._arm_now
        self._qpos_log[tick] = d.qpos
        self._t_log[tick] = sim.t_s
        self._s_log[tick] = task.s
        self._speed_log[tick] = task.sdot
        self._sensor_log[tick] = sensor_ok
        self._actions.append(decision.action.value)
        self._reasons.append(decision.reason)
        if est is not None:
            self._est_log[tick, 0] = shoulder + est.elbow_rel_shoulder_m
            self._est_log[tick, 1] = shoulder + est.wrist_rel_shoulder_m
        if counts is not None:
            self._fsr_rows.append(counts)
            self._fsr_ticks.append(tick)
        c5 = clock()
        stage = self._stage
        stage["policy"] += c2 - c1
        stage["control"] += c3 - c2
        stage["physics"] += c4 - c3
        stage["truth"] += c5 - c4
        self.n_ticks = tick + 1
        self.decision = decision
        self._sensed = False
        if task.done:
            self.completion_s = sim.t_s - PREROLL_S
        return decision

    @property
    def latest_counts(self) -> np.ndarray | None:
        """The FSR counts of the frame the latest :meth:`sense` read (None: no frame)."""
        return self._counts

    def tick_truth(self, tick: int) -> TickTruth:
        """The ground truth after ``tick``: the true arm's capsule clearances (what
        :meth:`finish` computes for all ticks at once; a reward needs it as the trial
        runs), the contacts and the path speed."""
        arm = self._arm_log[tick]
        segs = arm_capsules(arm[None, 0], arm[None, 1], arm[None, 2])
        sweep = self.runner.sweep
        ahead = sweep.segments_ahead_many(self._s_log[tick : tick + 1], GT_HORIZON_S)
        dist = segment_distances(segs, ahead)
        dist -= ARM_RADII_M[:, None]
        dist -= ROBOT_RADIUS_M
        n_now = sweep.segments_m.shape[1]
        return TickTruth(
            clearance_now_m=float(dist[..., :n_now].min()),
            clearance_ahead_m=float(dist.min()),
            contacts=int(self._contacts_log[tick]),
            path_speed=float(self._speed_log[tick]),
        )

    def finish(self) -> TrialResult:
        """The ground truth over all ticks run, the score and the log (the trial may have
        been stopped early: it is scored over the ticks it ran)."""
        clock = time.perf_counter
        c0 = clock()
        n = self.n_ticks
        runner = self.runner
        arm = self._arm_log[:n]
        segs = arm_capsules(arm[:, 0], arm[:, 1], arm[:, 2])
        ahead = runner.sweep.segments_ahead_many(self._s_log[:n], GT_HORIZON_S)
        n_now = runner.sweep.segments_m.shape[1]  # the first sample of "ahead" is now
        dist = segment_distances(segs, ahead)
        dist -= ARM_RADII_M[:, None]
        dist -= ROBOT_RADIUS_M
        clearance_now = dist[..., :n_now].min(axis=(-2, -1))
        clearance_ahead = dist.min(axis=(-2, -1))
        in_preroll_log = np.arange(n) < self.n_preroll
        action_log = np.asarray(self._actions)
        speed_log = self._speed_log[:n]
        log = TrialLog(
            t_s=self._t_log[:n],
            in_preroll=in_preroll_log,
            path_speed=speed_log,
            action=action_log,
            reason=np.asarray(self._reasons),
            sensor_ok=self._sensor_log[:n],
            true_clearance_now_m=clearance_now,
            true_clearance_ahead_m=clearance_ahead,
            mesh_distance_m=self._mesh_log[:n],
            contacts=self._contacts_log[:n],
            true_elbow_m=arm[:, 1],
            true_wrist_m=arm[:, 2],
            est_elbow_m=self._est_log[:n, 0],
            est_wrist_m=self._est_log[:n, 1],
            fsr_counts=np.asarray(self._fsr_rows) if self._fsr_rows else np.empty((0, N_CHANNELS)),
            fsr_tick=np.asarray(self._fsr_ticks, dtype=np.int64),
            qpos=self._qpos_log[:n],
        )
        live = ~in_preroll_log
        score = score_trial(
            CONTROL_DT_S,
            clearance_now[live],
            clearance_ahead[live],
            speed_log[live],
            action_log[live] == "pause",
            self._contacts_log[:n][live],
            self._mesh_log[:n][live],
        )
        stage = self._stage
        truth_s = stage["truth"] + clock() - c0
        device_s = float(getattr(self.estimates, "device_s", 0.0))
        stage_s = {
            "physics": stage["physics"],
            "control": stage["control"],
            "device": device_s,
            "estimator": max(stage["stream"] - device_s, 0.0),
            "policy": stage["policy"],
            "ground_truth": truth_s,
            "recording": 0.0,
        }
        return TrialResult(
            config=self.config,
            score=score,
            description=self.description,
            task_completed=self.completion_s is not None,
            completion_time_s=self.completion_s,
            wall_time_s=time.perf_counter() - self._t0,
            log=log,
            stage_s=stage_s,
        )

    def close(self) -> None:
        """Give the BLAS/torch thread settings back (idempotent)."""
        self._blas.close()
