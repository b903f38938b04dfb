"""SerialSource over real ptys and pyserial URLs: parsing, stalls, unplug and replug."""

import os
import time
import tty

import numpy as np
import pytest
import serial

from twin.devices.protocol import encode_frames
from twin.devices.serial_source import SerialSource
from twin.errors import DeviceError
from twin.frames import FrameStatus, FsrFrames


def _wire(start: int, n: int) -> bytes:
    counts = (np.arange(n)[:, None] + np.arange(32)) % 1024
    return encode_frames(
        np.arange(start, start + n), np.arange(start, start + n) * 10_000, counts
    ).tobytes()


def _read_until(src: SerialSource, n_rows: int, timeout_s: float = 5.0) -> FsrFrames:
    blocks, got = [], 0
    deadline = time.monotonic() + timeout_s
    while got < n_rows and time.monotonic() < deadline:
        b = src.read()
        blocks.append(b)
        got += len(b)
    return FsrFrames.concatenate(blocks)


class _Pty:
    """A bare pty with a stable symlink, standing in for a USB device node."""

    def __init__(self, link):
        self.link = link
        self.plug()

    def plug(self):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        tmp = self.link.with_name("tmp-link")
        tmp.symlink_to(os.ttyname(self.slave))
        os.replace(tmp, self.link)

    def unplug(self):
        self.link.unlink()
        os.close(self.master)
        os.close(self.slave)
        self.master = self.slave = None

    def close(self):
        if self.master is not None:
            self.unplug()


def test_loop_url_delivers_frames():
    ser = serial.serial_for_url("loop://", timeout=0.01)
    src = SerialSource(ser)
    try:
        ser.write(_wire(0, 20))
        rows = _read_until(src, 20)
        assert rows.seq.tolist() == list(range(20))
        assert (rows.status == FrameStatus.OK).all()
        assert rows.t_host_s is not None and np.isfinite(rows.t_host_s).all()
    finally:
        src.close()


def test_url_port_without_data_reports_a_stall():
    src = SerialSource("loop://")
    try:
        t0 = time.monotonic()
        while not src.stalled and time.monotonic() - t0 < 1.0:
            src.read()
        assert src.stalled
        assert src.stall.events[0].detected_s - src.stall.events[0].last_valid_s >= 0.050
    finally:
        src.close()


def test_unplug_and_replug_reopens_the_same_path(tmp_path):
    dev = _Pty(tmp_path / "ttyFMG0")
    src = SerialSource(str(dev.link))
    try:
        os.write(dev.master, _wire(0, 10))
        assert _read_until(src, 10).seq.tolist() == list(range(10))
        dev.unplug()
        deadline = time.monotonic() + 2
        while src.connected and time.monotonic() < deadline:
            src.read()
        assert src.disconnects == 1 and not src.connected
        for _ in range(5):  # retries fail while the device is away
            src.read()
        assert src.reconnects == 0
        dev.plug()
        deadline = time.monotonic() + 2
        while not src.connected and time.monotonic() < deadline:
            src.read()
        assert src.reconnects == 1
        os.write(dev.master, _wire(15, 10))  # 5 frames were sampled while unplugged
        rows = _read_until(src, 15)
        assert rows.seq.tolist() == list(range(10, 25))
        assert (rows.status[:5] == FrameStatus.DROPPED).all()
        assert src.stats()["stalls"] >= 1
    finally:
        src.close()
        dev.close()


def test_without_reconnect_a_disconnect_is_an_error(tmp_path):
    dev = _Pty(tmp_path / "ttyFMG0")
    src = SerialSource(str(dev.link), reconnect=False)
    try:
        dev.unplug()
        with pytest.raises(DeviceError, match="disconnected"):
            for _ in range(100):
                src.read()
    finally:
        src.close()
        dev.close()


def test_missing_port_is_a_clear_error(tmp_path):
    with pytest.raises(DeviceError, match="cannot open serial port"):
        SerialSource(str(tmp_path / "nothing"))


def test_device_restart_starts_a_new_clock_fit():
    ser = serial.serial_for_url("loop://", timeout=0.01)
    src = SerialSource(ser)
    try:
        for start in range(600_000, 600_300, 50):  # device time about 6000 s
            ser.write(_wire(start, 50))  # loop:// buffers 4 KiB: write in pieces
            _read_until(src, 50)
        assert src.stats()["clock"]["frames"] == 300
        ser.write(_wire(0, 5))  # restarted: seq and device time from 0
        _read_until(src, 5)
        st = src.stats()
        assert st["parser"]["seq_resets"] == 1
        assert st["clock"]["frames"] == 5
        assert abs(st["clock"]["offset_s"] - st["clock"]["min_offset_s"]) < 0.1
    finally:
        src.close()


def test_a_device_gone_for_good_ends_with_a_device_error(tmp_path):
    """Unplugged and never back: the live source gives up (no endless retry)."""
    dev = _Pty(tmp_path / "ttyFMG0")
    src = SerialSource(str(dev.link), give_up_s=0.3)
    try:
        os.write(dev.master, _wire(0, 5))
        assert len(_read_until(src, 5)) == 5
        dev.unplug()
        # The message says why the port could not be reopened (the link is gone).
        reason = r"\(disconnected; the last reopen failed: .*No such file"
        with pytest.raises(DeviceError, match=r"no valid frame for .* " + reason):
            while True:  # ends only by the DeviceError
                src.read()
    finally:
        src.close()
        dev.close()


def test_connected_but_every_frame_lost_ends_with_a_device_error(tmp_path):
    dev = _Pty(tmp_path / "ttyFMG0")
    src = SerialSource(str(dev.link), give_up_s=0.3)
    try:
        with pytest.raises(DeviceError, match=r"connected but silent or garbled"):
            while True:
                os.write(dev.master, b"\x00garbage" * 8)  # bytes, never a valid frame
                src.read()
        assert src.frames_ok == 0
    finally:
        src.close()
        dev.close()
