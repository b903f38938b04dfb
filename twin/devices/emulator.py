"""DeviceEmulator: the FMG device's wire stream on a pseudo-terminal, with injected faults.

The emulator owns the pty's master side and keeps a symlink to the slave (like udev's
/dev/serial/by-id links), so a host opens one stable path and finds the device again after
an emulated unplug. Behaviour, as a host sees it:

- Streaming starts when a host first opens the port (an Uno restarts on the DTR pulse of
  an open); the open is seen as the TIOCPKT flush packet pyserial's open causes.
- Frames are paced by the monotonic clock at ``t0 + k / rate_hz`` (no drift
  accumulation); a late emulator catches up by writing every frame that is due at once.
- Faults come from a :class:`~twin.devices.faults.FaultSpec`; everything injected is
  recorded in :meth:`stats` (what was sent and what was broken).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import math
import os
import select
import struct
import subprocess
import sys
import tempfile
import termios
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np

from twin.devices.faults import CORRUPT_KINDS, GARBAGE_MAX_BYTES, FaultSpec, TimedFault
from twin.devices.protocol import FRAME_LEN, encode_frames
from twin.errors import DeviceError
from twin.frames import ADC_MAX_COUNT, N_CHANNELS, SAMPLE_RATE_HZ

HOST_OPEN_TIMEOUT_S = 60.0
WRITE_STUCK_S = 5.0  # a host that reads nothing for this long has gone: stop
DRAIN_TIMEOUT_S = 1.0
DRAIN_QUIET_S = 0.020
_TIOCPKT_FLUSHREAD = 0x01


class CountsSource(Protocol):
    """What the emulator streams: counts of frames ``start .. start+n-1``, shape (n, 32)."""

    def counts(self, start: int, n: int) -> np.ndarray: ...


class ArrayCounts:
    """Counts from an array (a recording or an NPZ), frames x 32.

    Args:
        counts: shape (N, 32), values 0..1023.
        name: how the stats name the source.
    """

    def __init__(self, counts: np.ndarray, name: str) -> None:
        counts = np.asarray(counts)
        if counts.ndim != 2 or counts.shape[1] != N_CHANNELS:
            raise ValueError(f"counts must be (N, {N_CHANNELS}), got {counts.shape}")
        self._counts = counts.astype(np.uint16)
        self.name = name

    def __len__(self) -> int:
        return len(self._counts)

    def counts(self, start: int, n: int) -> np.ndarray:
        return self._counts[start : start + n]


class _Pty:
    """One pty (master in packet mode, slave kept open so written bytes are never lost)."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)  # no echo, no line discipline: bytes pass unchanged
        self.path = os.ttyname(self.slave)
        fcntl.ioctl(self.master, termios.TIOCPKT, struct.pack("i", 1))
        os.set_blocking(self.master, False)
        self.host_opened = False

    def poll_host_open(self, timeout_s: float = 0.0) -> bool:
        """True once a host has opened the slave (its open flushes input: a packet)."""
        while not self.host_opened:
            ready, _, _ = select.select([self.master], [], [], timeout_s)
            if not ready:
                break
            try:
                packet = os.read(self.master, 4096)
            except BlockingIOError:
                continue
            except OSError:
                break
            if packet and packet[0] & _TIOCPKT_FLUSHREAD:
                self.host_opened = True
        return self.host_opened

    def unread_bytes(self) -> int:
        """Bytes written that the host has not read yet."""
        buf = fcntl.ioctl(self.slave, termios.FIONREAD, b"\0\0\0\0")
        return struct.unpack("i", buf)[0]

    def drain(self, timeout_s: float = DRAIN_TIMEOUT_S) -> int:
        """Wait until the host has read everything written, or ``timeout_s`` has passed;
        returns the bytes left unread.

        The slave's queue must stay empty for DRAIN_QUIET_S: bytes written to the master
        pass through the tty layer's flip buffer before they are counted as readable.
        """
        end = time.monotonic() + timeout_s
        quiet_since: float | None = None
        while (now := time.monotonic()) < end:
            if self.unread_bytes():
                quiet_since = None
            elif quiet_since is None:
                quiet_since = now
            elif now - quiet_since >= DRAIN_QUIET_S:
                return 0
            time.sleep(0.001)
        return self.unread_bytes()

    def close(self) -> None:
        for fd in (self.master, self.slave):
            with contextlib.suppress(OSError):  # already closed
                os.close(fd)


def check_link_path(link: Path) -> None:
    """``link`` may be created: its folder exists, and nothing is there but a stale pty link.

    A symlink into ``/dev/pts`` is what an emulator leaves when it is killed; anything
    else (a file, a folder, another link) belongs to someone and is never replaced.

    Raises:
        DeviceError: the folder is missing, or ``link`` is taken.
    """
    if not link.parent.is_dir():
        raise DeviceError(f"--link {link}: folder {link.parent} does not exist")
    if link.is_symlink():
        target = os.readlink(link)
        if target.startswith("/dev/pts/"):
            return  # a pty link: this emulator's own, or one a killed emulator left
        raise DeviceError(f"--link {link}: a symlink to {target} is there; refusing to replace it")
    if link.exists():
        kind = "folder" if link.is_dir() else "file"
        raise DeviceError(
            f"--link {link}: a {kind} is there; refusing to replace it (choose a new path)"
        )


class DeviceEmulator:
    """An emulated FMG device on a pty.

    Args:
        source: the counts to stream (a TestPatternGenerator or ArrayCounts).
        source_name: how the stats name the source.
        rate_hz: frames per second (100 = the real device; higher for fast tests).
        faults: what to inject.
        link: the stable path to create (a symlink to the current pty); default a fresh
            temporary folder's ``ttyFMG0``.
        record_write_times: keep (first_seq, n_frames, monotonic time) of every write.
    """

    def __init__(
        self,
        source: CountsSource,
        source_name: str,
        rate_hz: float = SAMPLE_RATE_HZ,
        faults: FaultSpec | None = None,
        link: str | Path | None = None,
        record_write_times: bool = False,
    ) -> None:
        if not rate_hz > 0:
            raise ValueError("rate_hz must be positive")
        self.source = source
        self.source_name = source_name
        self.rate_hz = float(rate_hz)
        self.faults = faults or FaultSpec()
        self._own_dir = link is None
        if link is not None:
            check_link_path(Path(link))
        self.link = (
            Path(tempfile.mkdtemp(prefix="twin-emu-")) / "ttyFMG0" if link is None else Path(link)
        )
        self._rng = np.random.default_rng(self.faults.seed)
        self._pty: _Pty | None = None
        self._stop = threading.Event()
        self.write_times: list[tuple[int, int, float]] | None = [] if record_write_times else None
        self._stats: dict = {
            "format": "fmg-twin-emulator-stats",
            "source": source_name,
            "rate_hz": self.rate_hz,
            "faults": self.faults.text,
            "seed": self.faults.seed,
            "drift_ppm": self.faults.drift_ppm,
            "frames_total": 0,
            "frames_sent": 0,
            "frames_lost": 0,
            "seqs_lost": [],
            "seqs_corrupted": [],
            "corrupted": [],
            "garbage_bursts": 0,
            "garbage_bytes": 0,
            "stalls": [],
            "disconnects": [],
            "ptys": [],
            "link": str(self.link),
            "max_lateness_ms": 0.0,
            "bytes_unread_at_end": 0,
            "started_monotonic_s": None,
            "ended_monotonic_s": None,
            "stopped_early": False,
        }

    # -- lifecycle --------------------------------------------------------------------------

    def open(self) -> Path:
        """Create the pty and the link; returns the link path (what a host opens)."""
        self._new_pty()
        return self.link

    def stop(self) -> None:
        """Ask :meth:`run` to finish after the current write (thread-safe)."""
        self._stop.set()

    def close(self) -> None:
        """Close the pty and remove the link (and the temporary folder it made)."""
        if self._pty is not None:
            self._remove_own_link(self._pty.path)
            self._pty.close()
            self._pty = None
        if self._own_dir:
            with contextlib.suppress(OSError):  # someone put a file there; leave it
                self.link.parent.rmdir()

    def stats(self) -> dict:
        """What was sent and what was broken (JSON-ready)."""
        return self._stats

    # -- streaming --------------------------------------------------------------------------

    def run(self, n_frames: int | None, host_open_timeout_s: float = HOST_OPEN_TIMEOUT_S) -> dict:
        """Stream ``n_frames`` frames (None: until :meth:`stop`), then drain and return stats.

        Raises:
            DeviceError: no host opened the port in time, or the host stopped reading.
        """
        if self._pty is None:
            self.open()
        pty = self._pty
        assert pty is not None
        deadline = time.monotonic() + host_open_timeout_s
        while not pty.poll_host_open(0.05):
            if self._stop.is_set():
                return self._finish(stopped=True)
            if time.monotonic() > deadline:
                raise DeviceError(f"no host opened {self.link} within {host_open_timeout_s:.0f} s")
        period = 1.0 / self.rate_hz
        t0 = time.monotonic()
        self._stats["started_monotonic_s"] = t0
        drift = 1.0 + self.faults.drift_ppm * 1e-6
        shift = 0.0  # schedule shift from stalls (the device was not sampling)
        events: list[tuple[int, str, TimedFault]] = sorted(
            [(f.at_frame, "stall", f) for f in self.faults.stalls]
            + [(f.at_frame, "disconnect", f) for f in self.faults.disconnects],
            key=lambda e: e[0],
        )
        k = 0
        total = math.inf if n_frames is None else n_frames
        while k < total and not self._stop.is_set():
            while events and events[0][0] <= k:
                _, what, fault = events.pop(0)
                self._sleep_until(t0 + shift + k * period)
                if what == "stall":
                    self._stats["stalls"].append(
                        {
                            "at_frame": k,
                            "start_monotonic_s": time.monotonic(),
                            "duration_ms": fault.duration_s * 1e3,
                        }
                    )
                    shift += fault.duration_s
                else:
                    self._disconnect(k, fault)
                    # Frames due while unplugged were sampled into a dead link.
                    k_lost = int((time.monotonic() - t0 - shift) / period) + 1
                    k_lost = int(min(k_lost, total, events[0][0] if events else total))
                    if k_lost > k:
                        self._stats["frames_total"] += k_lost - k
                        self._lose(np.arange(k, k_lost))
                        k = k_lost
            now = time.monotonic()
            k_due = int((now - t0 - shift) / period) + 1
            limit = min(total, events[0][0] if events else total)
            k_due = int(min(k_due, limit))
            if k_due <= k:
                self._sleep_until(t0 + shift + k * period)
                continue
            idx = np.arange(k, k_due)
            sched = t0 + shift + idx * period
            t_us = np.rint((sched - t0) * drift * 1e6).astype(np.int64)
            self._send(idx, t_us, is_last=k_due >= total, now=now, sched0=float(sched[0]))
            k = k_due
        return self._finish(stopped=k < total)

    def _send(
        self, idx: np.ndarray, t_us: np.ndarray, is_last: bool, now: float, sched0: float
    ) -> None:
        st = self._stats
        st["frames_total"] += len(idx)
        pty = self._pty
        if pty is None or not pty.poll_host_open():
            self._lose(idx)
            return
        counts = self.source.counts(int(idx[0]), len(idx))
        if len(counts) < len(idx):
            raise DeviceError(
                f"source {self.source_name} ran out of frames at frame {idx[0] + len(counts)}"
            )
        rec = encode_frames(idx, t_us, counts)
        chunks = self._apply_faults(rec, idx, last_index=len(idx) - 1 if is_last else -1)
        st["max_lateness_ms"] = max(st["max_lateness_ms"], (now - sched0) * 1e3)
        self._write_all(pty, chunks)
        st["frames_sent"] += len(idx)
        if self.write_times is not None:
            self.write_times.append((int(idx[0]), len(idx), time.monotonic()))

    def _lose(self, idx: np.ndarray) -> None:
        """Frames sampled while unplugged (or before the host reopened): they go nowhere."""
        self._stats["frames_lost"] += len(idx)
        _extend_ranges(self._stats["seqs_lost"], int(idx[0]), int(idx[-1]))

    def _apply_faults(self, rec: np.ndarray, idx: np.ndarray, last_index: int) -> bytes:
        """Wire bytes of the frames with corruption and garbage applied (per-frame RNG draws)."""
        spec = self.faults
        if spec.corrupt_p == 0.0 and spec.garbage_p == 0.0:
            return rec.tobytes()
        rng = self._rng
        st = self._stats
        out = bytearray()
        raw = rec.view(np.uint8).reshape(len(rec), FRAME_LEN)
        for i in range(len(rec)):
            seq = int(idx[i])
            frame = bytearray(raw[i].tobytes())
            corrupt = rng.random() < spec.corrupt_p
            garbage = rng.random() < spec.garbage_p
            if i == last_index:
                corrupt = garbage = False  # keep every fault observable by the host
            if corrupt:
                kind = CORRUPT_KINDS[int(rng.integers(len(CORRUPT_KINDS)))]
                frame = self._corrupt(frame, rec[i : i + 1], kind)
                st["corrupted"].append({"seq": seq, "kind": kind})
                st["seqs_corrupted"].append(seq)
            out += frame
            if garbage:
                n = int(rng.integers(1, GARBAGE_MAX_BYTES + 1))
                out += rng.integers(0, 256, n, dtype=np.uint8).tobytes()
                st["garbage_bursts"] += 1
                st["garbage_bytes"] += n
        return bytes(out)

    def _corrupt(self, frame: bytearray, rec1: np.ndarray, kind: str) -> bytearray:
        rng = self._rng
        if kind == "crc":
            pos = int(rng.integers(3, FRAME_LEN))
            frame[pos] ^= int(rng.integers(1, 256))
        elif kind == "length":
            frame[2] = (frame[2] + int(rng.integers(1, 256))) % 256
        elif kind == "range":
            counts = rec1["counts"].copy()
            counts[0, int(rng.integers(N_CHANNELS))] = int(rng.integers(ADC_MAX_COUNT + 1, 1 << 16))
            frame = bytearray(encode_frames(rec1["seq"], rec1["t_us"], counts).tobytes())
        else:  # partial
            frame = frame[: int(rng.integers(8, FRAME_LEN))]
        return frame

    def _write_all(self, pty: _Pty, data: bytes) -> None:
        view = memoryview(data)
        stuck_since: float | None = None
        while view:
            try:
                n = os.write(pty.master, view)
                view = view[n:]
                stuck_since = None
            except BlockingIOError:
                now = time.monotonic()
                stuck_since = now if stuck_since is None else stuck_since
                if now - stuck_since > WRITE_STUCK_S:
                    raise DeviceError(
                        f"host stopped reading {self.link} (buffer full for 5 s)"
                    ) from None
                select.select([], [pty.master], [], 0.01)
            except OSError as exc:
                if exc.errno == errno.EIO:
                    raise DeviceError(f"pty {pty.path} failed: {exc}") from exc
                raise

    def _disconnect(self, k: int, fault: TimedFault) -> None:
        """Unplug: drain, close the pty, remove the link; replug after ``fault.duration_s``."""
        pty = self._pty
        assert pty is not None
        unread = pty.drain() if pty.host_opened else pty.unread_bytes()
        start = time.monotonic()
        self._remove_own_link(pty.path)
        pty.close()
        self._pty = None
        event = {
            "at_frame": k,
            "start_monotonic_s": start,
            "downtime_ms": fault.duration_s * 1e3,
            "bytes_unread_at_close": unread,
        }
        self._stats["disconnects"].append(event)
        # The device keeps sampling while unplugged: the main loop counts those frames lost.
        self._sleep_until(start + fault.duration_s)
        self._new_pty()
        event["replugged_monotonic_s"] = time.monotonic()

    def _new_pty(self) -> None:
        pty = _Pty()
        self._stats["ptys"].append(pty.path)
        # A fresh name: a file the user keeps beside the link is never touched.
        tmp = self.link.with_name(f".{self.link.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
        try:
            check_link_path(self.link)  # nothing has moved in since the last check
            tmp.symlink_to(pty.path)
            os.replace(tmp, self.link)  # atomic: a host never sees a half-made link
        except OSError as exc:
            pty.close()
            raise DeviceError(f"--link {self.link}: cannot create the link ({exc})") from exc
        finally:
            if tmp.is_symlink():
                tmp.unlink()
        self._pty = pty

    def _remove_own_link(self, pty_path: str) -> None:
        """Remove the link only while it is still the symlink this emulator made."""
        with contextlib.suppress(OSError):
            if self.link.is_symlink() and os.readlink(self.link) == pty_path:
                self.link.unlink()

    def _sleep_until(self, t: float) -> None:
        while not self._stop.is_set():
            dt = t - time.monotonic()
            if dt <= 0:
                return
            self._stop.wait(min(dt, 0.05))

    def _finish(self, stopped: bool) -> dict:
        pty = self._pty
        if pty is not None and pty.host_opened:
            self._stats["bytes_unread_at_end"] = pty.drain()
        self._stats["ended_monotonic_s"] = time.monotonic()
        self._stats["stopped_early"] = stopped
        self._stats["seqs_corrupted"].sort()
        return self._stats


def _extend_ranges(ranges: list[list[int]], first: int, last: int) -> None:
    """Append [first, last] to sorted inclusive ranges, merging with the last one if adjacent."""
    if ranges and ranges[-1][1] + 1 == first:
        ranges[-1][1] = last
    else:
        ranges.append([first, last])


def run_in_thread(
    emulator: DeviceEmulator, n_frames: int | None
) -> tuple[threading.Thread, Callable[[], dict]]:
    """Start ``emulator.run(n_frames)`` in a daemon thread; returns (thread, result getter).

    The getter re-raises what the run raised.
    """
    box: dict = {}

    def target() -> None:
        try:
            box["stats"] = emulator.run(n_frames)
        except BaseException as exc:  # handed to the caller
            box["error"] = exc

    thread = threading.Thread(target=target, name="fmg-emulator", daemon=True)
    thread.start()

    def result() -> dict:
        thread.join()
        if "error" in box:
            raise box["error"]
        return box["stats"]

    return thread, result


class EmulatorProcess:
    """``twin emulate-device --pty ARGS`` in a subprocess, as a context manager.

    Entering starts it and reads the port path from its first line; leaving stops it
    (SIGTERM, then SIGKILL) and closes its pipes, so a failing test never leaves it behind.

    Args:
        args: the options after ``emulate-device --pty``.
        start_timeout_s: how long to wait for the path line.
    """

    def __init__(self, args: list[str], start_timeout_s: float = 20.0) -> None:
        self.args = args
        self.start_timeout_s = start_timeout_s
        self.path: str = ""
        self.proc: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> EmulatorProcess:
        cmd = [sys.executable, "-m", "twin.devices.cli", "emulate-device", "--pty", *self.args]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], self.start_timeout_s)
        line = self.proc.stdout.readline().decode().strip() if ready else ""
        if not line:
            err = self._stop()
            raise DeviceError(f"emulator did not print its port path: {err}")
        self.path = line
        return self

    def wait(self, timeout_s: float = 20.0) -> int:
        """Wait for the emulator to finish on its own; returns its exit code."""
        assert self.proc is not None
        return self.proc.wait(timeout_s)

    def __exit__(self, exc_type: object, *exc: object) -> None:
        err = self._stop()
        if exc_type is not None and err:
            # The block failed: what the emulator said is the first thing to read.
            print(f"emulator stderr:\n{err}", file=sys.stderr)

    def _stop(self) -> str:
        proc = self.proc
        if proc is None:
            return ""
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5.0)
        err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
        self.proc = None
        return err
