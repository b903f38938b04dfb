"""The emulated device over a real pty, read by pyserial: order, loss, faults, pacing."""

import json
import os
import threading
import time

import numpy as np
import pytest

from twin.devices.emulator import (
    ArrayCounts,
    DeviceEmulator,
    EmulatorProcess,
    _Pty,
    run_in_thread,
)
from twin.devices.serial_source import SerialSource
from twin.devices.synthetic import TestPatternGenerator
from twin.errors import DeviceError
from twin.frames import FrameStatus, FsrFrames


def _collect(src: SerialSource, n_rows: int, timeout_s: float) -> FsrFrames:
    blocks, got = [], 0
    deadline = time.monotonic() + timeout_s
    while got < n_rows and time.monotonic() < deadline:
        b = src.read()
        blocks.append(b)
        got += len(b)
    return FsrFrames.concatenate(blocks)


def test_10000_frames_arrive_in_order_none_lost(tmp_path):
    stats_path = tmp_path / "emu.json"
    n = 10_000
    args = ["--frames", str(n), "--rate", "5000", "--seed", "7", "--stats", str(stats_path)]
    with EmulatorProcess(args) as emu:
        src = SerialSource(emu.path)
        try:
            rows = _collect(src, n, timeout_s=30)
        finally:
            src.close()
        assert emu.wait() == 0
    sent = json.loads(stats_path.read_text())
    assert sent["frames_sent"] == n and sent["frames_lost"] == 0
    assert rows.seq.tolist() == list(range(n))
    assert (rows.status == FrameStatus.OK).all()
    assert np.array_equal(rows.counts, TestPatternGenerator(seed=7).counts(0, n))
    assert src.parser.stats.bytes_discarded == 0
    assert src.stats()["disconnects"] == 0


FAULTS = "corrupt=0.01,garbage=0.005,stall=3000:200ms,disconnect=6000:300ms,drift=-5000ppm,seed=3"


#: Frames of the faulty run. The host retries its reopen 250 ms apart, so it gets back in
#: 0 or 0.25 s after the replug. With 10,000 the stream ran on for only 0.5 s after the
#: replug (measured); a host held off the CPU past that never got back in, all 4,000
#: frames after the disconnect were lost and it gave up. 20,000 leave 2.5 s.
FAULTY_FRAMES = 20_000


def _faulty_run(tmp_path) -> tuple[FsrFrames, dict, dict]:
    """20,000 frames at 5 kHz with the full fault mix: (rows read, host stats, emulator's)."""
    stats_path = tmp_path / "emu.json"
    n = FAULTY_FRAMES
    args = ["--frames", str(n), "--rate", "5000", "--faults", FAULTS, "--stats", str(stats_path)]
    with EmulatorProcess(args) as emu:
        src = SerialSource(emu.path)
        try:
            rows = _collect(src, n, timeout_s=60)
        finally:
            src.close()
        assert emu.wait() == 0
    return rows, src.stats(), json.loads(stats_path.read_text())


def test_faults_are_all_counted_and_every_valid_frame_is_delivered(tmp_path):
    rows, st, sent = _faulty_run(tmp_path)
    n = FAULTY_FRAMES
    corrupted = set(sent["seqs_corrupted"])
    lost = {s for a, b in sent["seqs_lost"] for s in range(a, b + 1)}
    assert len(corrupted) > 50 and sent["garbage_bursts"] > 20 and len(lost) > 0
    assert {c["kind"] for c in sent["corrupted"]} == {"crc", "length", "range", "partial"}

    # Every sequence number exactly once, in order.
    assert rows.seq.tolist() == list(range(n))
    status = rows.status
    # Every corrupt frame is counted, at its own sequence number.
    assert set(np.flatnonzero(status == FrameStatus.CORRUPT).tolist()) == corrupted
    # Every frame lost while unplugged is reported dropped; nothing else is.
    assert set(np.flatnonzero(status == FrameStatus.DROPPED).tolist()) == lost
    # Every valid frame is delivered, with its content.
    ok = np.flatnonzero(status == FrameStatus.OK)
    assert set(ok.tolist()) == set(range(n)) - corrupted - lost
    assert np.array_equal(rows.counts[ok], TestPatternGenerator(seed=0).counts(0, n)[ok])
    # Resync within one frame: the frame right after each damaged one arrives intact.
    after = [s + 1 for s in corrupted if s + 1 < n and s + 1 not in corrupted | lost]
    assert (status[after] == FrameStatus.OK).all()
    parser = st["parser"]
    assert parser["damaged_unattributed"] == 0
    assert parser["crc_errors"] + parser["partial_frames"] + parser["length_errors"] + parser[
        "range_errors"
    ] == len(corrupted)
    assert st["disconnects"] == 1 and st["reconnects"] == 1
    assert st["stalls"] >= 1  # the 200 ms stall (a loaded host may see more gaps)
    # The emulator closed its ptys only once the host had read every byte.
    assert [d["bytes_unread_at_close"] for d in sent["disconnects"]] == [0]
    assert sent["bytes_unread_at_end"] == 0


@pytest.mark.timing
def test_the_stall_and_the_drift_are_measured_on_the_host_clock(tmp_path):
    """The 200 ms stall is reported no earlier than 50 ms after the last valid frame and
    close to its start; the device's -5,000 ppm drift is measured. The lower bound is the
    detector's rule; the upper bounds leave room for a loaded machine (measured idle:
    50.1 ms, docs/devices.md)."""
    rows, st, sent = _faulty_run(tmp_path)
    # The device's drift, from the lower envelope of host - device time (the frames read
    # soonest after they were sent) before the stall at frame 3000: a reader held off the
    # CPU makes arrivals late, never early, so the envelope stays put under load, where the
    # least-squares fit of ClockSync does not (seen: +3,759 ppm on a load of 8; ClockSync's
    # own fit is tested on exact times in test_devices_clock.py).
    ok = rows.status == FrameStatus.OK
    early = ok & (rows.seq < 1000)
    late = ok & (rows.seq >= 2000) & (rows.seq < 3000)
    lag = rows.t_host_s - rows.t_s
    i, j = np.flatnonzero(early)[np.argmin(lag[early])], np.flatnonzero(late)[np.argmin(lag[late])]
    rate = 1.0 + (lag[j] - lag[i]) / (rows.t_s[j] - rows.t_s[i])  # host s per device s
    drift_ppm = (1.0 / rate - 1.0) * 1e6
    assert drift_ppm == pytest.approx(-5000, abs=2000)  # the device runs slow
    stall = sent["stalls"][0]
    start = stall["start_monotonic_s"]
    # The host sees the last frame before the stall a little after the device sent it
    # (more so on a loaded machine): match the event within 30 ms of the stall's start.
    events = [e for e in st["stall_events"] if abs(e["last_valid_s"] - start) < 0.030]
    assert len(events) == 1, st["stall_events"]
    e = events[0]
    assert 0.050 <= e["detected_s"] - e["last_valid_s"] < 0.150
    assert e["detected_s"] - start < 0.150
    assert e["duration_s"] == pytest.approx(0.2, abs=0.06)


@pytest.mark.timing
def test_real_rate_is_paced_without_drift(tmp_path):
    """100 Hz for 1.5 s: arrivals stay on the k * 10 ms grid (no accumulation). Bounds are
    medians (robust to single late frames) with room for a loaded machine; accumulated
    oversleep would shift the last frames by ~15 ms, far outside them."""
    n = 150
    stats_path = tmp_path / "emu.json"
    with EmulatorProcess(["--frames", str(n), "--stats", str(stats_path)]) as emu:
        src = SerialSource(emu.path)
        try:
            rows = _collect(src, n, timeout_s=30)
        finally:
            src.close()
        assert emu.wait() == 0
    sent = json.loads(stats_path.read_text())
    assert sent["rate_hz"] == 100.0
    assert rows.seq.tolist() == list(range(n))
    # Offsets of the arrivals from the k * 10 ms grid. The machine is shared, so single
    # frames may be late; pacing off the monotonic clock means lateness never accumulates
    # (sleeping one period per frame would add the oversleep of each: ~0.1 ms x 150).
    off = rows.t_host_s - rows.t_host_s[0] - np.arange(n) * 0.010
    off -= np.median(off)
    assert np.median(np.abs(off)) < 0.003
    assert abs(np.median(off[-30:]) - np.median(off[:30])) < 0.005  # no drift over 1.5 s
    assert np.median(np.diff(rows.t_host_s)) == pytest.approx(0.010, abs=0.001)
    assert np.isfinite(sent["max_lateness_ms"]) and sent["max_lateness_ms"] >= 0.0
    assert np.allclose(np.diff(rows.t_s), 0.010, atol=1e-6)  # device clock: exact period


def test_file_source_counts_are_streamed(tmp_path):
    counts = TestPatternGenerator(seed=9).counts(0, 300)
    emu = DeviceEmulator(ArrayCounts(counts, "array"), "array", rate_hz=3000.0)
    path = emu.open()
    _, result = run_in_thread(emu, 300)
    src = SerialSource(str(path))
    try:
        rows = _collect(src, 300, timeout_s=10)
    finally:
        src.close()
        result()
        emu.close()
    assert np.array_equal(rows.counts, counts)


def test_no_host_is_an_error_after_the_timeout():
    emu = DeviceEmulator(TestPatternGenerator(), "synthetic")
    emu.open()
    try:
        with pytest.raises(DeviceError, match="no host opened"):
            emu.run(10, host_open_timeout_s=0.1)
    finally:
        emu.close()


def test_link_never_replaces_or_deletes_what_it_did_not_make(tmp_path):
    src = TestPatternGenerator(seed=0)
    precious = tmp_path / "data.csv"
    precious.write_text("keep me")
    with pytest.raises(DeviceError, match=r"a file is there; refusing to replace it"):
        DeviceEmulator(src, "t", link=precious)
    assert precious.read_text() == "keep me"
    (tmp_path / "dir").mkdir()
    with pytest.raises(DeviceError, match=r"a folder is there"):
        DeviceEmulator(src, "t", link=tmp_path / "dir")
    with pytest.raises(DeviceError, match=r"folder .*missing does not exist"):
        DeviceEmulator(src, "t", link=tmp_path / "missing" / "tty")
    other = tmp_path / "other-link"
    other.symlink_to(precious)
    with pytest.raises(DeviceError, match=r"a symlink to .*data.csv is there"):
        DeviceEmulator(src, "t", link=other)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.csv", "dir", "other-link"]


def test_stale_pty_link_is_reused_and_only_the_own_link_is_removed(tmp_path):
    link = tmp_path / "ttyFMG0"
    link.symlink_to("/dev/pts/999999")  # what a killed emulator leaves behind
    emu = DeviceEmulator(TestPatternGenerator(seed=0), "t", link=link)
    path = emu.open()
    assert path == link and link.is_symlink() and link.resolve().exists()
    # Someone puts a file where the link was while the emulator runs: close leaves it.
    link.unlink()
    link.write_text("not yours")
    emu.close()
    assert link.read_text() == "not yours"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ttyFMG0"]  # no temp link left


def test_a_failing_block_shows_what_the_emulator_said(capfd):
    """A test that fails inside the block gets the emulator's stderr beside its own error."""
    with (
        pytest.raises(RuntimeError, match="the host gave up"),
        EmulatorProcess(["--frames", "10"]),
    ):
        raise RuntimeError("the host gave up")
    err = capfd.readouterr().err
    assert "emulator stderr:" in err and "emulated FMG device on" in err


@pytest.mark.timing
def test_drain_waits_for_a_slow_host_and_counts_what_a_stopped_one_left():
    """A host reading 2 kB in 64-byte sips 50 ms apart (1.6 s in all) gets every byte
    when the drain waits long enough; a host that reads nothing leaves the bytes counted
    when the drain's time is up."""
    pty = _Pty()
    host = os.open(pty.path, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(pty.master, b"x" * 2048)
        got = bytearray()

        def sip() -> None:
            while len(got) < 2048:
                time.sleep(0.05)
                got.extend(os.read(host, 64))

        reader = threading.Thread(target=sip, daemon=True)
        reader.start()
        assert pty.drain(timeout_s=5.0) == 0
        reader.join(5.0)
        assert len(got) == 2048
        os.write(pty.master, b"y" * 100)
        assert pty.drain(timeout_s=0.5) == 100
    finally:
        os.close(host)
        pty.close()
