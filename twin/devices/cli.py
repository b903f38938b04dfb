"""``twin emulate-device``, ``twin record-device`` and ``twin replay``."""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from policies import POLICIES
from twin import checks
from twin.devices.emulator import ArrayCounts, DeviceEmulator
from twin.devices.faults import FaultSpec
from twin.devices.protocol import BAUD_RATE
from twin.devices.recording import (
    MAGIC,
    FileSource,
    RecordingWriter,
    load_frames_npz,
    recorded_ok_counts,
)
from twin.devices.serial_source import SerialSource
from twin.devices.source import FsrSource
from twin.devices.synthetic import TestPatternGenerator
from twin.errors import InputFormatError, TwinError
from twin.estimation.null import NullEstimator
from twin.frames import SAMPLE_RATE_HZ
from twin.io import atomic_write_json, check_output_path
from twin.paths import shipped_checkpoints
from twin.seeds import check_seed

STATUS_PERIOD_S = 0.5
#: Where ``twin replay --rerun`` writes without --rerun-file (replay has no --out).
DEFAULT_REPLAY_RRD = "replay.rrd"
#: The policies a stream can run: every registered one that does not need the true pose.
STREAM_POLICIES = sorted(n for n, cls in POLICIES.items() if not cls.uses_ground_truth)


def emulate_device(
    pty: Annotated[
        bool,
        typer.Option("--pty", help="Serve the device on a pseudo-terminal (the only transport)."),
    ] = False,
    source: Annotated[
        str,
        typer.Option(
            help="'synthetic' = the seeded test-pattern generator (not a body model), or FILE: "
            "a wire recording (.fmgrec) or an NPZ with 'counts' (frames x 32)."
        ),
    ] = "synthetic",
    frames: Annotated[
        int | None,
        typer.Option(help="Frames to send (default: all of FILE; synthetic: until Ctrl-C)."),
    ] = None,
    faults: Annotated[
        str | None,
        typer.Option(
            help="Fault SPEC (docs/protocol.md), e.g. "
            "corrupt=0.01,garbage=0.005,stall=500:200ms,disconnect=800,seed=3."
        ),
    ] = None,
    stats: Annotated[
        Path | None, typer.Option(help="Write what was sent and broken to this JSON file.")
    ] = None,
    rate: Annotated[
        float, typer.Option(help="Frames per second (the device: 100).")
    ] = SAMPLE_RATE_HZ,
    seed: Annotated[int, typer.Option(help="Seed of the synthetic test pattern.")] = 0,
    link: Annotated[
        Path | None,
        typer.Option(help="Stable path to create (symlink to the pty); default a temp dir."),
    ] = None,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="Print the stats JSON on stdout at the end (after the path)."),
    ] = False,
) -> None:
    """Emulate the FMG device on a pty: prints the port path first, then streams at --rate Hz.

    Streaming starts when a host opens the port. The path is a symlink that survives an
    emulated disconnect (like /dev/serial/by-id).
    """
    if not pty:
        raise TwinError("emulate-device needs --pty (the only transport it offers)")
    _check_values(rate=rate, frames=frames, seed=seed, stats=stats)  # before any streaming
    spec = FaultSpec.parse(faults)
    counts_source, name, available = _emulator_source(source, seed)
    n = frames if frames is not None else available
    if n is not None and available is not None and n > available:
        raise InputFormatError(f"{source}: --frames {n} asked, the file has {available} frames")
    emulator = DeviceEmulator(counts_source, name, rate_hz=rate, faults=spec, link=link)
    previous = signal.signal(signal.SIGTERM, lambda *_: emulator.stop())
    try:
        path = emulator.open()
        print(path, flush=True)
        typer.echo(f"emulated FMG device on {emulator.stats()['ptys'][-1]} -> {path}", err=True)
        try:
            result = emulator.run(n)
        except KeyboardInterrupt:
            result = emulator.stats()
            result["stopped_early"] = True
    finally:
        signal.signal(signal.SIGTERM, previous)
        emulator.close()
    if stats is not None:
        atomic_write_json(stats, result)
    if json_out:
        typer.echo(json.dumps(result))
    typer.echo(
        f"sent {result['frames_sent']} frames, lost {result['frames_lost']}, corrupted "
        f"{len(result['seqs_corrupted'])}, garbage {result['garbage_bytes']} B",
        err=True,
    )


def record_device(
    port: Annotated[str, typer.Option(help="Serial port path, pty or pyserial URL.")],
    out: Annotated[
        Path, typer.Option(help="The wire recording to write (.fmgrec, docs/protocol.md).")
    ],
    frames: Annotated[
        int | None, typer.Option(help="Stop after this many frames (ok + corrupt + dropped).")
    ] = None,
    seconds: Annotated[
        float | None,
        typer.Option("--seconds", "--duration-s", help="Stop after this many seconds."),
    ] = None,
    baud: Annotated[int, typer.Option(help="Line rate.")] = BAUD_RATE,
    stats: Annotated[
        Path | None, typer.Option(help="Also write the final stats to this JSON file.")
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="Print the stats as one JSON line.")
    ] = False,
) -> None:
    """Capture a device stream to a wire recording, with a live status line on stderr."""
    _check_values(frames=frames, seconds=seconds, stats=stats, out=out)
    writer = RecordingWriter(out, header={"port": port, "baudrate": baud})
    with writer:
        src = SerialSource(port, baudrate=baud, tap=writer.write)
        rows = 0
        start = time.monotonic()
        next_status = start + STATUS_PERIOD_S
        try:
            while (frames is None or rows < frames) and (
                seconds is None or time.monotonic() - start < seconds
            ):
                rows += len(src.read())
                if time.monotonic() >= next_status:
                    next_status += STATUS_PERIOD_S
                    _status_line(src, start)
        except KeyboardInterrupt:
            pass  # Ctrl-C ends a capture; the recording is kept
        finally:
            src.close()
    _status_line(src, start)
    sys.stderr.write("\n")
    result = {
        "out": str(out),
        "records": writer.records,
        "wall_s": time.monotonic() - start,
        **src.stats(),
    }
    if stats is not None:
        atomic_write_json(stats, result)
    typer.echo(json.dumps(result, indent=None if json_out else 2))


def replay(
    ctx: typer.Context,
    port: Annotated[
        str | None, typer.Option(help="Live: serial port path, pty or pyserial URL.")
    ] = None,
    file: Annotated[
        Path | None, typer.Option(help="Recorded: a wire recording or an NPZ of frames.")
    ] = None,
    frames: Annotated[
        int | None, typer.Option(help="Stop after this many frames (ok + corrupt + dropped).")
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print only the stats JSON.")] = False,
    estimator: Annotated[
        str,
        typer.Option(
            help="Streaming estimator: a checkpoint folder, a shipped checkpoint "
            f"({', '.join(shipped_checkpoints()) or 'none shipped'}), or "
            f"'{NullEstimator.name}': no estimator, so a policy that uses the estimate is "
            "paused by the fail-safe on every decision (stream statistics only)."
        ),
    ] = NullEstimator.name,
    policy: Annotated[
        str,
        typer.Option(
            help=f"Policy ({', '.join(STREAM_POLICIES)}, or learned:DIR), deciding against "
            "the twin's robot on its path, under the trial loop's fail-safe."
        ),
    ] = "failsafe-only",
    seconds: Annotated[
        float | None,
        typer.Option("--seconds", "--max-wall-s", help="Live: stop after this many seconds."),
    ] = None,
    baud: Annotated[int, typer.Option(help="Line rate (live).")] = BAUD_RATE,
    rerun: Annotated[
        bool,
        typer.Option(
            "--rerun",
            help="Also write a Rerun recording (.rrd) of the replay, to --rerun-file "
            f"(default {DEFAULT_REPLAY_RRD}). The older '--rerun PATH' still works.",
        ),
    ] = False,
    rerun_file: Annotated[
        Path | None,
        typer.Option("--rerun-file", help="Where --rerun writes (implies --rerun)."),
    ] = None,
) -> None:
    """Run the streaming estimator and a policy on a live or recorded stream; ends with stats JSON.

    JSON keys: frames_ok, frames_corrupt, frames_dropped, stalls, decisions, pause_reasons,
    estimator, policy, rows, latency_ms (live), wall_s, source (the source's own stats),
    and recording with --rerun.
    """
    if (port is None) == (file is None):
        raise TwinError("replay needs exactly one of --port PATH or --file FILE")
    from twin.hri.hil import HilLoop, resolve_estimator, resolve_policy  # torch: on use only

    rrd = _rerun_path(ctx.args, rerun, rerun_file)
    _check_values(frames=frames, seconds=seconds, out=rrd)
    pol = resolve_policy(policy)
    est = resolve_estimator(estimator)
    src: FsrSource = SerialSource(port, baudrate=baud) if port is not None else FileSource(file)  # type: ignore[arg-type]
    if rrd is not None:
        from twin.record.replay import TapSource, record_replay

        src = TapSource(src)  # type: ignore[assignment]
    loop = HilLoop(src, est, pol, estimator_name=estimator, keep_log=rrd is not None)
    try:
        result = loop.run(max_frames=frames, max_seconds=seconds)
    except KeyboardInterrupt:
        result = loop.stats()
    finally:
        src.close()
    if rrd is not None:
        result["recording"] = record_replay(src, loop.log, rrd, str(port or file))  # type: ignore[arg-type]
    if not json_out:
        typer.echo(
            f"frames ok {result['frames_ok']}, corrupt {result['frames_corrupt']}, dropped "
            f"{result['frames_dropped']}, stalls {result['stalls']}; decisions "
            f"{result['decisions']} (estimator {estimator}, policy {policy})",
            err=True,
        )
    typer.echo(json.dumps(result, indent=None if json_out else 2))


def _check_values(
    rate: float | None = None,
    frames: int | None = None,
    seconds: float | None = None,
    seed: int | None = None,
    stats: Path | None = None,
    out: Path | None = None,
) -> None:
    """The device commands' values, checked before a port opens or a frame is sent."""
    if rate is not None:
        checks.positive(rate, "--rate")
    if frames is not None:
        checks.count(frames, "--frames", minimum=1)
    if seconds is not None:
        checks.positive(seconds, "--seconds")
    if seed is not None:
        check_seed(seed)
    for flag, path in (("--stats", stats), ("--out", out)):
        if path is not None:
            check_output_path(path, flag)


def register(app: typer.Typer) -> None:
    """Add the device commands to the root ``twin`` app."""
    app.command("emulate-device")(emulate_device)
    app.command("record-device")(record_device)
    # Extra arguments are allowed only for the older spelling ``--rerun PATH``.
    app.command("replay", context_settings={"allow_extra_args": True})(replay)


def _rerun_path(extra: list[str], rerun: bool, rerun_file: Path | None) -> Path | None:
    """Where replay records: --rerun-file, the older ``--rerun PATH``, the default, or None.

    Raises:
        TwinError: arguments replay does not take.
    """
    if extra and not (rerun and len(extra) == 1 and rerun_file is None):
        raise TwinError(f"replay takes no arguments, got {' '.join(extra)!r}")
    if extra:
        return Path(extra[0])
    if rerun_file is not None:
        return rerun_file
    return Path(DEFAULT_REPLAY_RRD) if rerun else None


def _emulator_source(source: str, seed: int) -> tuple[Any, str, int | None]:
    """(counts source, its name, frames available or None for unbounded)."""
    if source == "synthetic":
        return TestPatternGenerator(seed=seed), f"synthetic test pattern (seed={seed})", None
    path = Path(source)
    if not path.is_file():
        raise InputFormatError(f"--source {source!r}: expected 'synthetic' or an existing file")
    with open(path, "rb") as f:
        is_wire = f.read(len(MAGIC)) == MAGIC
    if is_wire:
        counts = recorded_ok_counts(path)
    else:
        frames = load_frames_npz(path)
        counts = frames.counts[frames.ok]
    if len(counts) == 0:
        raise InputFormatError(f"{path}: no valid frames to emulate")
    return ArrayCounts(counts, str(path)), str(path), len(counts)


def _status_line(src: SerialSource, start: float) -> None:
    elapsed = max(time.monotonic() - start, 1e-9)
    p = src.parser.stats
    sys.stderr.write(
        f"\r{src.frames_ok / elapsed:7.1f} Hz | ok {src.frames_ok} corrupt {src.frames_corrupt} "
        f"dropped {src.frames_dropped} | crc {p.crc_errors} partial {p.partial_frames} len "
        f"{p.length_errors} range {p.range_errors} | discarded {p.bytes_discarded} B | stalls "
        f"{len(src.stall.events)} | reconnects {src.reconnects}   "
    )
    sys.stderr.flush()


app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False)
register(app)

if __name__ == "__main__":
    try:
        app()
    except TwinError as exc:
        typer.secho(f"error: {exc}", err=True, fg=typer.colors.RED)
        sys.exit(2)
