"""Hardware in the loop (twin/hri/hil.py): a stream through the streaming estimator and a
trial policy, under the trial loop's fail-safe, against the twin's robot; over a real pty."""

import json
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from twin.cli import app
from twin.devices.emulator import EmulatorProcess
from twin.devices.protocol import encode_frames
from twin.devices.recording import FileSource, RecordingWriter
from twin.devices.serial_source import SerialSource
from twin.devices.source import FramePacedSource, SimulatedSource
from twin.devices.synthetic import TestPatternGenerator
from twin.errors import TwinError
from twin.estimation.streaming import Estimate, NullEstimator
from twin.frames import FsrFrames
from twin.hri.hil import HilLoop, SimulatedRobot, resolve_estimator, resolve_policy
from twin.io import atomic_save_npz


def test_resolvers():
    assert isinstance(resolve_estimator("none"), NullEstimator)
    assert resolve_policy("failsafe-only").name == "failsafe-only"
    assert resolve_policy("pause_resume").uses_estimate
    with pytest.raises(TwinError, match="unknown policy"):
        resolve_policy("no_such_policy_here")
    with pytest.raises(TwinError, match="true arm pose"):
        resolve_policy("oracle")


def _recording(path, gap_after: int, gap_s: float):
    """100 Hz frames with one silent gap, as a wire recording."""
    counts = TestPatternGenerator(seed=2).counts(0, 60)
    wire = encode_frames(np.arange(60), np.arange(60) * 10_000, counts)
    with RecordingWriter(path, t0_s=0.0) as w:
        for k in range(60):
            t = 0.01 * k + (gap_s if k > gap_after else 0.0)
            w.write(t, "data", wire[k : k + 1].tobytes())
    return path


def test_without_an_estimator_the_fail_safe_holds_and_a_stall_is_reported(tmp_path):
    src = FileSource(_recording(tmp_path / "r.fmgrec", gap_after=29, gap_s=0.2))
    loop = HilLoop(src, NullEstimator(), resolve_policy("failsafe-only"), "none", keep_log=True)
    out = loop.run()
    assert (out["frames_ok"], out["frames_corrupt"], out["frames_dropped"]) == (60, 0, 0)
    assert out["stalls"] == 1
    assert out["estimator"] == "none" and out["policy"] == "failsafe-only"
    # No estimate: every frame's decision is a fail-safe pause; the robot never moves.
    assert out["decisions"]["go"] == 0
    assert out["pause_reasons"]["no_estimate"] == 60
    # 210 ms gap: the stall is declared at 50 ms and paused on every 10 ms tick after it.
    assert 15 <= out["pause_reasons"]["stall"] <= 17
    assert out["decisions"]["pause"] == 60 + out["pause_reasons"]["stall"]
    log = loop.log
    stall_ticks = [t for s, r, t in zip(log.seq, log.reason, log.t_s, strict=True) if s < 0]
    assert set(r for s, r in zip(log.seq, log.reason, strict=True) if s < 0) == {"stall"}
    assert min(stall_ticks) == pytest.approx(0.29 + 0.05, abs=0.011)
    assert max(stall_ticks) < 0.5
    assert out["latency_ms"] is None  # a recording has no live arrival times
    assert loop.robot.task is None  # never consulted, never built


def test_a_late_built_robot_is_where_an_early_built_one_is(robot_ws):
    """The robot is built on first need; the fail-safe pauses before are replayed on it."""
    policy = resolve_policy("failsafe-only")
    early, late = SimulatedRobot(robot_ws), SimulatedRobot(robot_ws)
    early.build()
    far = Estimate(np.array([0.0, 0.0, -0.3]), np.array([0.0, 0.0, -0.55]), 0.03, 0.04)
    ticks = [None] * 40 + [far] * 150 + [None] * 20 + [far] * 30
    for est in ticks:
        a = early.decide(policy, est, True, True)
        b = late.decide(policy, est, True, True)
        assert a == b
    assert late.task is not None and late.t_s == early.t_s
    assert (late.task.s, late.task.sdot) == (early.task.s, early.task.sdot)
    assert late.task.s > 1.0  # the robot did move on the 180 go ticks


@pytest.fixture(scope="module")
def robot_ws():
    from twin.fmg.layout import attach_fmg_device
    from twin.scene.workstation import Workstation

    return Workstation(muscles=False, attachments=(attach_fmg_device,))


@pytest.fixture(scope="module")
def trial_frames() -> FsrFrames:
    """The FMG model's stream for a simulated 4 s reach, as a trial's sensing makes it."""
    from twin.hri import sensing
    from twin.mocap.synthetic import generate_session

    return sensing.trial_frames(generate_session("reach", 400, seed=1), seed=1)


def test_decisions_wait_for_the_estimator_and_follow_the_fail_safe(trial_frames, robot_ws):
    est = resolve_estimator("default")
    loop = HilLoop(
        SimulatedSource(trial_frames),
        est,
        resolve_policy("failsafe-only"),
        "default",
        robot=SimulatedRobot(robot_ws),
        keep_log=True,
    )
    out = loop.run()
    n = len(trial_frames)
    assert out["frames_ok"] == n
    assert out["pause_reasons"]["no_estimate"] == est.window - 1
    assert out["decisions"] == {"go": n - est.window + 1, "pause": est.window - 1}
    estimates = np.array(loop.log.estimate_m)
    assert np.isnan(estimates[: est.window - 1]).all()
    assert np.isfinite(estimates[est.window - 1 :]).all()


def _emulate_npz(tmp_path, frames: FsrFrames, rate_hz: int) -> EmulatorProcess:
    # The NPZ layout `twin fmg simulate` writes (time axis named `t`).
    np.savez(tmp_path / "trial.npz", t=frames.t_s, seq=frames.seq, counts=frames.counts)
    return EmulatorProcess(["--source", str(tmp_path / "trial.npz"), "--rate", str(rate_hz)])


def _frame_decisions(log):
    return [(s, d, r) for s, d, r in zip(log.seq, log.decision, log.reason, strict=True) if s >= 0]


def test_a_stream_through_the_pty_decides_as_in_process(tmp_path, trial_frames, robot_ws):
    """The FMG model's stream for a simulated reach, served by the emulated device over a
    real pty and read by pyserial, reaches the shipped estimator and the pause_resume policy
    (against the simulated robot) exactly as the in-process SimulatedSource delivers it:
    same estimates, same decisions, same reasons."""
    frames = trial_frames
    n = len(frames)

    def loop(source):
        return HilLoop(
            source,
            resolve_estimator("default"),
            resolve_policy("pause_resume"),
            "default",
            robot=SimulatedRobot(robot_ws),
            keep_log=True,
        )

    direct = loop(SimulatedSource(frames))
    direct_out = direct.run()
    # Half the device's rate: a consumer slowed by a loaded machine (a decision here takes
    # up to ~10 ms) keeps up, so no frame is still unread when the emulator exits.
    with _emulate_npz(tmp_path, frames, 50) as emu:
        src = SerialSource(emu.path)
        live = loop(src)
        try:
            live_out = live.run(max_frames=n, max_seconds=60)
        finally:
            src.close()

    assert live_out["frames_ok"] == direct_out["frames_ok"] == n, live_out
    np.testing.assert_array_equal(np.array(live.log.estimate_m), np.array(direct.log.estimate_m))
    decisions = _frame_decisions(live.log)
    assert decisions == _frame_decisions(direct.log)
    assert {d for _, d, _ in decisions} == {"go", "pause"}
    assert live_out["latency_ms"]["frames"] == n


def test_live_decision_latency_is_measured_for_every_frame(tmp_path, trial_frames, robot_ws):
    """Frame arrival to decision on a live pty: a latency for every frame, each a real
    positive delay. How small it is belongs to the benchmark (``benchmarks/devices_parser.py
    --decision-cost``, BENCHMARKS.md), not to a test on shared cores. At 50 Hz, so that a
    slowed consumer keeps up."""
    n = 200
    with _emulate_npz(tmp_path, trial_frames[:n], 50) as emu:
        src = SerialSource(emu.path)
        loop = HilLoop(
            src,
            resolve_estimator("default"),
            resolve_policy("pause_resume"),
            "default",
            robot=SimulatedRobot(robot_ws),
        )
        try:
            loop.run(max_frames=n, max_seconds=60)
        finally:
            src.close()
    lat_ms = np.array(loop.latency_s) * 1e3
    assert len(lat_ms) == n
    assert np.isfinite(lat_ms).all() and (lat_ms > 0.0).all()


@pytest.mark.timing
def test_trial_ticks_get_the_same_frame_from_the_pty_as_from_the_simulated_source(
    tmp_path, trial_frames
):
    """The trial loop reads one frame per 10 ms tick (twin.hri.sensing.SourceEstimateStream
    calls ``source.read()`` and ``source.stalled`` once a tick). Paced by FramePacedSource,
    the serial path serves the very rows SimulatedSource(chunk_frames=1) serves, tick by
    tick, even though the device delivers them in bursts at 2 kHz."""
    frames = trial_frames
    sim = SimulatedSource(frames)
    with _emulate_npz(tmp_path, frames, 2000) as emu:
        paced = FramePacedSource(SerialSource(emu.path))
        try:
            ticks, max_buffered = [], 0
            deadline = time.monotonic() + 60
            while len(ticks) < len(frames) and time.monotonic() < deadline:
                row = paced.read()
                max_buffered = max(max_buffered, paced.buffered)
                if len(row):
                    assert len(row) == 1
                    ticks.append(row)
                time.sleep(0.002)  # the tick's physics: slower than the 2 kHz device
        finally:
            paced.close()
    assert len(ticks) == len(frames)
    for tick in ticks:
        ref = sim.read()
        assert tick.seq[0] == ref.seq[0] and tick.status[0] == ref.status[0]
        assert np.array_equal(tick.counts, ref.counts)
    assert paced.stats()["frames_ok"] == len(frames)
    # The consumer lagged the device, yet no stall was declared while frames kept coming:
    # the only stall allowed is the real one after the emulator's last frame.
    last_arrival = float(ticks[-1].t_host_s[0])
    assert all(e.last_valid_s >= last_arrival for e in paced.stall.events)
    assert max_buffered > 0  # frames did arrive in bursts


def _untrained_paper_tst():
    """The StreamingEstimator (numpy fast path) on the paper-config Transformer with seeded
    initial weights. The code path is the real one; these weights make the robot both go
    and pause in this trial, which the path-equality check below needs (the shipped
    checkpoint runs in tests/test_hri_sensing.py)."""
    import torch

    from twin.data.normalise import Normaliser
    from twin.estimation.checkpoint import Checkpoint
    from twin.estimation.registry import build_model
    from twin.estimation.streaming import StreamingEstimator

    torch.manual_seed(0)
    pattern = TestPatternGenerator(2).counts(0, 2000).astype(np.float64)
    norm = Normaliser(pattern.mean(0), pattern.std(0), np.zeros(6), np.full(6, 0.1), 2000)
    model = build_model("transformer", 32, 128).eval()
    return StreamingEstimator(Checkpoint(model, "transformer", 32, 128, norm), fast=True)


@pytest.mark.slow
def test_a_trial_over_the_pty_decides_exactly_as_the_simulated_trial(tmp_path):
    """The trial loop itself (twin/hri TrialRunner, the pause_resume policy, the streaming
    estimator on its fast path) on a blocking trial: once with the device simulated in
    process, once with the same frames through the emulated device, a real pty and
    pyserial (FramePacedSource: one frame per tick). Every tick's action and counts agree."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # batch-1 inference; more threads only contend on 2 cores
    try:
        _trial_over_pty(tmp_path)
    finally:
        torch.set_num_threads(threads)


def _trial_over_pty(tmp_path) -> None:
    from twin.hri import sensing
    from twin.hri.trial import TrialConfig, TrialRunner

    runner = TrialRunner()
    cfg = TrialConfig("blocking", 0, 11, "pause_resume")
    # motion_for holds the last pose to the longest trial: frames exist for every tick.
    held, desc = runner.motion_for(cfg)
    frames = sensing.trial_frames(held, cfg.seed)
    direct = runner.run(
        cfg,
        held,
        estimates=sensing.SourceEstimateStream(SimulatedSource(frames), _untrained_paper_tst()),
        description=desc,
    )
    with _emulate_npz(tmp_path, frames, 2000) as emu:
        # Decisions, not liveness, are under test: a machine loaded by other jobs can starve
        # the emulator for longer than the live default's 10 s give-up (seen once).
        src = FramePacedSource(SerialSource(emu.path, give_up_s=120.0))
        try:
            live = runner.run(
                cfg,
                held,
                estimates=sensing.SourceEstimateStream(src, _untrained_paper_tst()),
                description=desc,
            )
        finally:
            src.close()
    assert len(live.log.action) == len(direct.log.action) > 500
    np.testing.assert_array_equal(live.log.action, direct.log.action)
    assert {"go", "pause"} <= set(direct.log.action)
    assert np.array_equal(np.array(live.log.fsr_counts), np.array(direct.log.fsr_counts))
    assert all(live.log.sensor_ok)
    assert live.score.as_dict() == direct.score.as_dict()


def test_replay_runs_the_trial_policy_on_a_recorded_stream(tmp_path):
    """`twin replay --policy pause_resume`: a trial policy on a recorded stream, deciding
    against the twin's robot on its path."""
    from twin.hri.sensing import trial_frames
    from twin.hri.trial import TrialConfig, TrialRunner

    runner = TrialRunner()
    motion, _ = runner.motion_for(TrialConfig("blocking", 0, 5, "pause_resume"))
    frames = trial_frames(motion, 5)
    n = 1200
    rec = tmp_path / "stream.npz"
    atomic_save_npz(rec, t=frames.t_s[:n], counts=frames.counts[:n])
    args = ["replay", "--file", str(rec), "--estimator", "default", "--policy", "pause_resume"]
    result = CliRunner().invoke(app, [*args, "--json"])
    assert result.exit_code == 0, result.output
    stats = json.loads(result.stdout.strip().splitlines()[-1])
    assert stats["policy"] == "pause_resume" and stats["estimator"] == "default"
    assert stats["frames_ok"] == n
    # One decision per valid frame; the first 127 wait for the estimator's window.
    assert sum(stats["decisions"].values()) == n
    assert stats["pause_reasons"]["no_estimate"] == 127
    assert stats["decisions"]["go"] > 0


def test_replay_refuses_a_policy_that_needs_the_true_pose(tmp_path):
    np.savez(tmp_path / "f.npz", counts=TestPatternGenerator(seed=1).counts(0, 5))
    result = CliRunner().invoke(
        app, ["replay", "--file", str(tmp_path / "f.npz"), "--policy", "oracle"]
    )
    assert isinstance(result.exception, TwinError) and "true arm pose" in str(result.exception)
