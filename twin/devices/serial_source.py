"""SerialSource: the device over pyserial (a real port, a pty, or a URL such as ``loop://``).

Unplug and replug: a failed read closes the port, flushes the parser's partial frame and
reopens the same path with exponential backoff (20 ms doubling to 250 ms), counting
``disconnects`` and ``reconnects``. Reads never ask pyserial for more bytes than are waiting,
so bytes that arrived before a disconnect are parsed, not lost with the failed read.
"""

from __future__ import annotations

import io
import select
import time
from collections.abc import Callable

import serial

from twin.devices.parser import FrameParser
from twin.devices.protocol import BAUD_RATE
from twin.devices.source import POLL_S, FsrSource
from twin.devices.stall import STALL_THRESHOLD_S
from twin.errors import DeviceError
from twin.frames import FsrFrames

BACKOFF_INITIAL_S = 0.020
BACKOFF_MAX_S = 0.250
#: A live source that has delivered no valid frame for this long (unplugged and not back,
#: or every frame lost) ends the command with a DeviceError instead of waiting forever.
GIVE_UP_S = 10.0

#: Called with (arrival_s, event, data) for every chunk read ("data") and every
#: "disconnect" / "reconnect" (data empty): what ``twin record-device`` writes.
Tap = Callable[[float, str, bytes], None]


class SerialSource(FsrSource):
    """Frames from a serial port.

    Args:
        port: a device path (/dev/ttyACM0, a pty or its symlink), a pyserial URL
            (anything with ``://``, opened by ``serial.serial_for_url``), or an open
            ``serial.SerialBase`` (used as is; not reopened after a failure).
        baudrate: line rate (115200 per the protocol; ignored by ptys and loop://).
        reconnect: reopen the port after a failure (else raise DeviceError).
        tap: optional callback receiving every raw chunk and link event.
        stall_threshold_s: the stall threshold.
        give_up_s: no valid frame for this long (disconnected, or connected and every
            frame lost) raises DeviceError from :meth:`read`; None waits forever.

    Raises:
        DeviceError: the port cannot be opened at all.
    """

    live = True

    def __init__(
        self,
        port: str | serial.SerialBase,
        baudrate: int = BAUD_RATE,
        reconnect: bool = True,
        tap: Tap | None = None,
        stall_threshold_s: float = STALL_THRESHOLD_S,
        give_up_s: float | None = GIVE_UP_S,
    ) -> None:
        super().__init__(stall_threshold_s)
        if give_up_s is not None and not give_up_s > 0:
            raise ValueError(f"give_up_s must be positive, got {give_up_s}")
        self.give_up_s = give_up_s
        self.parser = FrameParser()
        self.disconnects = 0
        self.reconnects = 0
        self.port_name = port if isinstance(port, str) else str(port.port)
        self._baudrate = baudrate
        self._reconnect = reconnect and isinstance(port, str)
        self._tap = tap
        self._backoff_s = BACKOFF_INITIAL_S
        self._next_try_s = 0.0
        self._fd: int | None = None
        self._last_open_error = ""  # why the latest reopen failed, for the give-up message
        if isinstance(port, str):
            self._ser: serial.SerialBase | None = None
            self._open(first=True)
        else:
            self._ser = port
            self._ser.timeout = POLL_S
            self._fd = None
        self.stall.start(time.monotonic())
        self._last_ok_s = time.monotonic()

    @property
    def at_end(self) -> bool:
        return False

    @property
    def connected(self) -> bool:
        """True while the port is open."""
        return self._ser is not None

    def now_s(self) -> float:
        return time.monotonic()

    def read(self, timeout_s: float = POLL_S) -> FsrFrames:
        """Rows parsed from the bytes that arrive within ``timeout_s`` (reconnecting if needed).

        Raises:
            DeviceError: no valid frame for ``give_up_s``.
        """
        self._check_alive()
        if self._ser is None:
            self._try_reopen(timeout_s)
            if self._ser is None:
                return self._account(FsrFrames.empty(), time.monotonic())
        try:
            data = self._read_waiting(timeout_s)
        except (serial.SerialException, OSError):
            self._on_failure()
            return self._account(FsrFrames.empty(), time.monotonic())
        now = time.monotonic()
        if not data:
            return self._account(FsrFrames.empty(), now)
        if self._tap is not None:
            self._tap(now, "data", data)
        rows = self._account(self._parsed(self.parser, data, now), now)
        if len(rows) and rows.ok.any():
            self._last_ok_s = now
        return rows

    def _check_alive(self) -> None:
        if self.give_up_s is None:
            return
        quiet_s = time.monotonic() - self._last_ok_s
        if quiet_s >= self.give_up_s:
            if self._ser is not None:
                state = "connected but silent or garbled"
            elif self._last_open_error:
                state = f"disconnected; the last reopen failed: {self._last_open_error}"
            else:
                state = "disconnected"
            raise DeviceError(
                f"serial port {self.port_name!r}: no valid frame for {quiet_s:.1f} s "
                f"({state}, {self.disconnects} disconnects); giving up"
            )

    def close(self) -> None:
        if self._ser is not None:
            self._ser.close()
            self._ser = None

    def stats(self) -> dict[str, object]:
        out = super().stats()
        out["disconnects"] = self.disconnects
        out["reconnects"] = self.reconnects
        out["parser"] = self.parser.stats.to_dict()
        return out

    def _read_waiting(self, timeout_s: float) -> bytes:
        ser = self._ser
        assert ser is not None
        # Wake no later than the moment a stall becomes due, so it is reported on time.
        due = self.stall.due_s()
        if due is not None:
            timeout_s = min(timeout_s, max(due - time.monotonic(), 0.0))
        waiting = ser.in_waiting
        if not waiting:
            if self._fd is not None:
                ready, _, _ = select.select([self._fd], [], [], timeout_s)
                if not ready:
                    return b""
            else:
                if ser.timeout != timeout_s:
                    ser.timeout = timeout_s
                first = ser.read(1)
                if not first:
                    return b""
                return first + (ser.read(ser.in_waiting) if ser.in_waiting else b"")
            waiting = ser.in_waiting
            if not waiting:
                # Readable but nothing to read: the device went away (pyserial's own test).
                raise serial.SerialException(
                    "device reports readiness to read but returned no data"
                )
        return ser.read(waiting)

    def _open(self, first: bool = False) -> bool:
        try:
            if "://" in self.port_name:
                ser = serial.serial_for_url(self.port_name, baudrate=self._baudrate, timeout=POLL_S)
            else:
                ser = serial.Serial(self.port_name, baudrate=self._baudrate, timeout=POLL_S)
        except (serial.SerialException, OSError, ValueError) as exc:
            if first:
                raise DeviceError(f"cannot open serial port {self.port_name!r}: {exc}") from exc
            self._last_open_error = str(exc)
            return False
        self._ser = ser
        self._last_open_error = ""
        try:
            self._fd = ser.fileno()
        except (AttributeError, io.UnsupportedOperation, serial.SerialException):
            self._fd = None  # URL handlers (loop://) have no descriptor: use pyserial's timeout
        return True

    def _on_failure(self) -> None:
        self.disconnects += 1
        if self._tap is not None:
            self._tap(time.monotonic(), "disconnect", b"")
        self.parser.flush_partial()
        try:
            if self._ser is not None:
                self._ser.close()
        except (serial.SerialException, OSError):
            pass  # the port is already gone; closing it is best effort
        self._ser = None
        if not self._reconnect:
            raise DeviceError(f"serial port {self.port_name!r} disconnected")
        self._backoff_s = BACKOFF_INITIAL_S
        self._next_try_s = time.monotonic() + self._backoff_s

    def _try_reopen(self, timeout_s: float) -> None:
        """Retry opening the port until it works or ``timeout_s`` has passed."""
        deadline = time.monotonic() + timeout_s
        while True:
            now = time.monotonic()
            if now >= self._next_try_s:
                if self._open():
                    self.reconnects += 1
                    if self._tap is not None:
                        self._tap(time.monotonic(), "reconnect", b"")
                    return
                self._backoff_s = min(2 * self._backoff_s, BACKOFF_MAX_S)
                self._next_try_s = now + self._backoff_s
            wait = min(self._next_try_s, deadline) - time.monotonic()
            if wait <= 0 and time.monotonic() >= deadline:
                return
            time.sleep(max(wait, 0.0))
