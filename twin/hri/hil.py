"""Hardware in the loop: FsrSource -> streaming estimator -> policy, under the trial loop's
fail-safe, against the twin's robot (``twin replay``).

The same decision path as a trial (:mod:`twin.hri.control`): the estimate becomes the
policy's :class:`policies.Observation` arm, the policy returns a :class:`policies.Decision`,
and :func:`twin.hri.control.fail_safe` holds the robot when the stream or the estimate is
not sound. A bare FSR stream carries no robot state, so the policy decides against the
simulated Panda (:class:`SimulatedRobot`): each decision advances the robot's looping
pick-and-place path by one control tick (paused, slowed or moving as decided), kinematically,
exactly as the trial loop's task would. The estimate is placed at the user's nominal
shoulder, as in the trial loop.

Cadence: a decision on every OK frame and, while the fail-safe holds for want of frames (a
stall, or none yet), on every poll tick without one (10 ms); between those the robot keeps
the last decision.

On a raw stream, ``--estimator none`` (:class:`twin.estimation.null.NullEstimator`)
has no estimate: a policy that uses one (``failsafe-only``, the default) is paused on every
decision, and the stats report the stream's health (frames, stalls, the pause reasons).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from policies import Action, Decision, Policy, make_policy
from policies.geometry import ArmPoints, RobotSweep
from twin.devices.source import POLL_S, FsrSource
from twin.errors import TwinError
from twin.estimation.null import NullEstimator
from twin.estimation.streaming import Estimate, StreamingEstimator, load_streaming_estimator
from twin.fmg.layout import attach_fmg_device
from twin.frames import FrameStatus, FsrFrames
from twin.hri.control import (
    FAILSAFE_TEXT,
    PAUSE_REASONS,
    HandSpeed,
    PauseReason,
    apply_decision,
    decide,
    fail_safe,
)
from twin.scene.task import PickAndPlaceTask
from twin.scene.workstation import CONTROL_DT_S, Workstation

#: The ``decisions`` keys of the stats: a slow-down counts as a go (the robot moves).
DECISIONS: tuple[str, ...] = ("go", "pause")
_OK = int(FrameStatus.OK)

Estimator = StreamingEstimator | NullEstimator


def resolve_estimator(name: str) -> Estimator:
    """The estimator ``twin replay --estimator NAME`` names: ``none``, a checkpoint folder
    or a shipped checkpoint (``default``).

    Raises:
        CheckpointError: no such checkpoint.
    """
    return load_streaming_estimator(name)


def resolve_policy(name: str) -> Policy:
    """The policy ``twin replay --policy NAME`` names, from ``policies.POLICIES``.

    Raises:
        TwinError: no such policy, or one that needs the true arm pose (a stream has none).
    """
    try:
        policy = make_policy(name)
    except ValueError as exc:
        raise TwinError(str(exc)) from None
    if policy.uses_ground_truth:
        raise TwinError(f"policy {name!r} needs the true arm pose, which a stream lacks")
    return policy


class SimulatedRobot:
    """The twin's Panda on its looping pick-and-place path: what a policy on a stream decides
    against.

    Built on first need (a workstation takes seconds): until then the fail-safe's pauses
    are only counted, and replayed on the path when it is built, so the robot's state is
    the same as if it had been built first.

    Args:
        ws: the workstation; the lean kinematic-human variant when None.
    """

    def __init__(self, ws: Workstation | None = None) -> None:
        self._ws = ws
        self.task: PickAndPlaceTask | None = None
        self.sweep: RobotSweep | None = None
        self.shoulder_m = np.zeros(3)
        self.t_s = 0.0
        self._pending_pauses = 0
        self.hand_speed = HandSpeed()

    def build(self) -> None:
        """Build the workstation, the path and its sweep now (idempotent)."""
        if self.task is not None:
            return
        if self._ws is None:
            self._ws = Workstation(muscles=False, attachments=(attach_fmg_device,))
        self.task = PickAndPlaceTask(self._ws, loop=True)
        self.sweep = RobotSweep(self._ws, self.task)
        self.shoulder_m = self._ws.shoulder_pos()
        for _ in range(self._pending_pauses):
            self.task.pause()
            self.task.step(CONTROL_DT_S)
        self._pending_pauses = 0

    def arm(self, estimate: Estimate | None) -> ArmPoints | None:
        """The estimated arm in the world: the estimate placed at the nominal shoulder."""
        if estimate is None:
            return None
        return ArmPoints(
            self.shoulder_m,
            self.shoulder_m + np.asarray(estimate.elbow_rel_shoulder_m),
            self.shoulder_m + np.asarray(estimate.wrist_rel_shoulder_m),
        )

    def decide(
        self, policy: Policy, estimate: Estimate | None, sensor_ok: bool, have_frame: bool
    ) -> tuple[Decision, PauseReason | None]:
        """One control tick: the decision under the fail-safe, applied to the robot.

        Args:
            policy: the policy.
            estimate: the estimator's latest output (None: none).
            sensor_ok: the stream is healthy (no stall).
            have_frame: a valid frame has arrived since the start.
        """
        if self.task is None:
            # Before the build the shoulder is at the origin: enough to judge finiteness.
            reason = fail_safe(policy, self.arm(estimate), sensor_ok, have_frame)
            if reason is not None:
                self._pending_pauses += 1
                self.t_s += CONTROL_DT_S
                return Decision.pause(FAILSAFE_TEXT[reason]), reason
            self.build()
        assert self.task is not None and self.sweep is not None
        error = float(getattr(estimate, "wrist_uncertainty_m", 0.0))
        arm = self.arm(estimate)
        speed = self.hand_speed.update(self.t_s, None if arm is None else arm.wrist_m)
        decision, reason = decide(
            policy,
            self.sweep,
            self.task,
            self.t_s,
            arm,
            error if math.isfinite(error) else 0.0,
            sensor_ok,
            have_frame,
            getattr(estimate, "region_m", None),
            speed,
            self.hand_speed.velocity_mps,
        )
        apply_decision(self.task, decision)
        self.task.step(CONTROL_DT_S)
        self.t_s += CONTROL_DT_S
        return decision, reason


@dataclass
class DecisionLog:
    """Every decision of a run, in order (for tests and recordings), and every estimate.

    Attributes:
        seq: the frame's sequence number, or -1 for a poll tick without a frame.
        decision: "go" or "pause" (a slow-down is a go).
        reason: the pause reason (one of ``PAUSE_REASONS``), or None.
        t_s: the source's clock at the decision.
        estimate_m: per OK frame, the estimate's elbow and wrist relative to the shoulder
            (6,), NaN while there is none.
    """

    seq: list[int] = field(default_factory=list)
    decision: list[str] = field(default_factory=list)
    reason: list[str | None] = field(default_factory=list)
    t_s: list[float] = field(default_factory=list)
    estimate_m: list[np.ndarray] = field(default_factory=list)


_NO_ESTIMATE_M = np.full(6, np.nan)


class HilLoop:
    """Runs a source through an estimator and a policy under the fail-safe, against the
    simulated robot.

    Args:
        source: any FsrSource.
        estimator: the streaming estimator (``update(counts) -> Estimate | None``).
        policy: a policy from ``policies`` that does not need the true pose.
        estimator_name: its name in the stats (``"none"`` for no estimator).
        policy_name: its name in the stats; the policy's own name when None.
        robot: the robot the policy decides against; a :class:`SimulatedRobot` when None.
        poll_s: the control period: the longest a read waits before a tick.
        keep_log: keep a :class:`DecisionLog` of every decision.

    Raises:
        TwinError: the policy needs the true arm pose.
    """

    def __init__(
        self,
        source: FsrSource,
        estimator: Estimator,
        policy: Policy,
        estimator_name: str,
        policy_name: str | None = None,
        robot: SimulatedRobot | None = None,
        poll_s: float = POLL_S,
        keep_log: bool = False,
    ) -> None:
        if policy.uses_ground_truth:
            raise TwinError(f"policy {policy.name!r} needs the true arm pose, which a stream lacks")
        self.source = source
        self.estimator = estimator
        self.policy = policy
        policy.reset()
        self.robot = robot if robot is not None else SimulatedRobot()
        if not (policy.uses_estimate and isinstance(estimator, NullEstimator)):
            # The policy will be consulted: build the robot before the stream flows, so that
            # the seconds it takes do not fall between two live frames.
            self.robot.build()
        self.estimator_name = estimator_name
        self.policy_name = policy_name if policy_name is not None else policy.name
        self.poll_s = poll_s
        self.log = DecisionLog() if keep_log else None
        self.decisions = dict.fromkeys(DECISIONS, 0)
        self.pause_reasons = dict.fromkeys(PAUSE_REASONS, 0)
        self.rows = 0
        self.latency_s: list[float] = []
        self._have_frame = False
        self._estimate: Estimate | None = None

    def step(self) -> FsrFrames:
        """One read and the decisions it brings; returns the rows read."""
        frames = self.source.read(self.poll_s)
        self.rows += len(frames)
        if len(frames) == 0:
            stalled = self.source.stalled
            if stalled or not self._have_frame:
                self._decide(-1, stalled, None)
            return frames
        ok = np.flatnonzero(frames.status == _OK).tolist()
        stalled = self.source.stalled
        for i in ok:
            self._have_frame = True
            self._estimate = self.estimator.update(frames.counts[i])
            if self.log is not None:
                est = self._estimate
                self.log.estimate_m.append(
                    _NO_ESTIMATE_M
                    if est is None
                    else np.concatenate([est.elbow_rel_shoulder_m, est.wrist_rel_shoulder_m])
                )
            arrival = None if frames.t_host_s is None else float(frames.t_host_s[i])
            self._decide(int(frames.seq[i]), stalled, arrival)
        return frames

    def run(
        self, max_frames: int | None = None, max_seconds: float | None = None
    ) -> dict[str, Any]:
        """Step until the source ends, ``max_frames`` rows were read, or ``max_seconds`` of
        wall time passed."""
        start = time.monotonic()
        while not self.source.at_end:
            if max_frames is not None and self.rows >= max_frames:
                break
            if max_seconds is not None and time.monotonic() - start >= max_seconds:
                break
            self.step()
        return self.stats(wall_s=time.monotonic() - start)

    def stats(self, wall_s: float | None = None) -> dict[str, Any]:
        """The run's stats JSON: the stream's counts first, then the decisions and details."""
        src = self.source.stats()
        lat = np.asarray(self.latency_s) * 1e3
        return {
            "frames_ok": src["frames_ok"],
            "frames_corrupt": src["frames_corrupt"],
            "frames_dropped": src["frames_dropped"],
            "stalls": src["stalls"],
            "decisions": dict(self.decisions),
            "pause_reasons": dict(self.pause_reasons),
            "estimator": self.estimator_name,
            "policy": self.policy_name,
            "rows": self.rows,
            "latency_ms": None
            if len(lat) == 0
            else {
                "frames": len(lat),
                "p50": float(np.percentile(lat, 50)),
                "p99": float(np.percentile(lat, 99)),
                "max": float(lat.max()),
            },
            "wall_s": wall_s,
            "source": src,
        }

    def _decide(self, seq: int, stalled: bool, arrival_s: float | None) -> None:
        # A tick without a frame has no fresh estimate: the fail-safe pauses.
        estimate = self._estimate if seq >= 0 else None
        decision, reason = self.robot.decide(self.policy, estimate, not stalled, self._have_frame)
        action = "pause" if decision.action is Action.PAUSE else "go"
        self.decisions[action] += 1
        if reason is not None:
            self.pause_reasons[reason] += 1
        if arrival_s is not None and self.source.live and math.isfinite(arrival_s):
            self.latency_s.append(time.monotonic() - arrival_s)
        if self.log is not None:
            self.log.seq.append(seq)
            self.log.decision.append(action)
            self.log.reason.append(None if reason is None else str(reason))
            self.log.t_s.append(self.source.now_s())
