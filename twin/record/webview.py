"""Rerun's web viewer serving a recording, and headless Chromium capturing it.

``rerun --serve-web`` hosts the viewer over HTTP and the recording over gRPC (like
``--web-viewer``, without opening a browser). The viewer streams the recording in after its
WebAssembly has started, so a one-shot ``chromium --screenshot`` fires too early: the page
is driven over the DevTools protocol instead, and captured once the viewer's active
recording (``window._handle.save_recording()``) has stopped growing. Chromium draws the 3D
view with its software rasterizer (SwiftShader). Every process is bounded by a timeout and
killed, with its process group, on the way out.
"""

from __future__ import annotations

import base64
import itertools
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
import urllib.parse
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path

from twin.errors import ViewerError
from twin.io import atomic_write_bytes

#: Chromium flags that work headless, as root, offline; SwiftShader draws WebGL.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)
#: Seconds the viewer's recording must stay the same size to count as loaded.
SETTLE_S = 3.0
POLL_S = 1.0
#: Expression giving the size (bytes) of the viewer's active recording; < 0 while none.
_LOADED_JS = (
    "(() => { try { return window._handle ? window._handle.save_recording().length : -1; }"
    " catch (e) { return -2; } })()"
)


def rerun_binary() -> str:
    """The ``rerun`` executable that ships with rerun-sdk (the CLI and viewer).

    Raises:
        ViewerError: it is not installed.
    """
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).parent / "rerun"
        if exe.is_file():
            return str(exe)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found is None:
        raise ViewerError("the `rerun` executable is missing: pip install rerun-sdk==0.41.0")
    return found


def chromium_binary() -> str:
    """Chromium (Debian's ``chromium`` package).

    Raises:
        ViewerError: no Chromium on PATH.
    """
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    raise ViewerError("no Chromium on PATH: apt-get install -y chromium")


def free_port() -> int:
    """A TCP port that is free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def viewer_url(http_port: int, grpc_port: int) -> str:
    """The page of a web viewer on ``http_port`` reading the recording on ``grpc_port``."""
    source = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
    return f"http://127.0.0.1:{http_port}/?url={source}"


def _stop(proc: subprocess.Popen) -> None:
    """Terminate ``proc`` and its process group (it was started in a session of its own)."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=5)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        with suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


def _wait_http(url: str, timeout_s: float, proc: subprocess.Popen, what: str) -> bytes:
    deadline = time.monotonic() + timeout_s
    while True:
        if proc.poll() is not None:
            raise ViewerError(f"{what} exited with code {proc.returncode} before serving {url}")
        try:
            with urllib.request.urlopen(url, timeout=2) as resp:
                return resp.read()
        except OSError:
            if time.monotonic() > deadline:
                raise ViewerError(f"{what} did not answer {url} within {timeout_s:.0f} s") from None
            time.sleep(0.2)


@dataclass(frozen=True)
class ServedRecording:
    """A web viewer serving one recording: open ``url`` in a browser."""

    url: str
    http_port: int
    grpc_port: int


@contextmanager
def serve_web(rrd: Path, timeout_s: float = 30.0) -> Iterator[ServedRecording]:
    """Serve ``rrd`` with Rerun's web viewer on free local ports while the block runs.

    Raises:
        ViewerError: the viewer did not start within ``timeout_s``.
    """
    http_port, grpc_port = free_port(), free_port()
    cmd = [
        rerun_binary(),
        "--serve-web",
        "--bind",
        "127.0.0.1",
        "--port",
        str(grpc_port),
        "--web-viewer-port",
        str(http_port),
        str(rrd),
    ]
    # CI=1 is the switch Rerun 0.41's analytics honour (it has no RERUN_* variable for it).
    env = {**os.environ, "CI": os.environ.get("CI", "1")}
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        start_new_session=True,
    )
    try:
        _wait_http(f"http://127.0.0.1:{http_port}/", timeout_s, proc, "rerun --serve-web")
        yield ServedRecording(viewer_url(http_port, grpc_port), http_port, grpc_port)
    finally:
        _stop(proc)


class _DevTools:
    """A minimal Chrome DevTools Protocol client over one page's websocket."""

    def __init__(self, ws, timeout_s: float) -> None:
        self.ws = ws
        self.timeout_s = timeout_s
        self._ids = itertools.count(1)

    def call(self, method: str, **params) -> dict:
        msg_id = next(self._ids)
        self.ws.send(json.dumps({"id": msg_id, "method": method, "params": params}))
        deadline = time.monotonic() + self.timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise ViewerError(f"DevTools: no answer to {method} in {self.timeout_s:.0f} s")
            msg = json.loads(self.ws.recv(timeout=left))
            if msg.get("id") == msg_id:  # events in between are not needed
                if "error" in msg:
                    raise ViewerError(f"DevTools {method}: {msg['error']}")
                return msg.get("result", {})

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return result.get("result", {}).get("value")


@contextmanager
def headless_page(width: int, height: int, timeout_s: float = 60.0) -> Iterator[_DevTools]:
    """A headless Chromium page of ``width`` x ``height`` CSS px, driven over DevTools."""
    from websockets.sync.client import connect

    cdp_port = free_port()
    with tempfile.TemporaryDirectory(prefix="twin-chromium-") as profile:
        cmd = [
            chromium_binary(),
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            f"--remote-debugging-port={cdp_port}",
            f"--window-size={width},{height}",
            "about:blank",
        ]
        proc = subprocess.Popen(
            cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
        )
        try:
            listing = _wait_http(
                f"http://127.0.0.1:{cdp_port}/json/list", timeout_s, proc, "chromium"
            )
            targets = [t for t in json.loads(listing) if t.get("type") == "page"]
            if not targets:
                raise ViewerError("chromium opened no page")
            with connect(
                targets[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=timeout_s
            ) as ws:
                page = _DevTools(ws, timeout_s)
                page.call(
                    "Emulation.setDeviceMetricsOverride",
                    width=width,
                    height=height,
                    deviceScaleFactor=1,
                    mobile=False,
                )
                yield page
        finally:
            _stop(proc)


def screenshot_recording(
    rrd: Path,
    png: Path,
    width: int = 1600,
    height: int = 1000,
    timeout_s: float = 240.0,
) -> int:
    """Serve ``rrd`` in the web viewer, load it in headless Chromium and save a PNG.

    Args:
        rrd: the recording.
        png: where the screenshot goes (written atomically).
        width: page width (px).
        height: page height (px).
        timeout_s: the longest the whole capture may take.

    Returns:
        The size (bytes) of the recording the viewer had loaded when captured.

    Raises:
        ViewerError: a process did not start, or the recording did not load in time.
    """
    deadline = time.monotonic() + timeout_s
    with serve_web(rrd) as served, headless_page(width, height) as page:
        page.call("Page.navigate", url=served.url)
        last, stable_since = -1, None
        while True:
            size = page.evaluate(_LOADED_JS)
            now = time.monotonic()
            if isinstance(size, int) and size > 0 and size == last:
                stable_since = stable_since or now
                if now - stable_since >= SETTLE_S:
                    break
            else:
                stable_since = None
            last = size
            if now > deadline:
                raise ViewerError(f"the web viewer had not loaded {rrd} in {timeout_s:.0f} s")
            time.sleep(POLL_S)
        shot = page.call("Page.captureScreenshot", format="png")
    atomic_write_bytes(Path(png), base64.b64decode(shot["data"]))
    return int(last)
