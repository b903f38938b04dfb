"""``twin fmg``: simulate the FMG device, plot a recording, report its sensitivities."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from twin import checks, seeds
from twin.body.profile import PAPER_PROFILES
from twin.errors import InputFormatError
from twin.io import atomic_save_npz, check_output_path, read_npz
from twin.mocap.synthetic import MOTION_KINDS

app = typer.Typer(
    help="The simulated FMG device (32 FSRs on harness and band).", no_args_is_help=True
)

#: Keys every ``twin fmg simulate`` file holds.
SIMULATE_KEYS = ("t", "counts", "elbow_rel_shoulder_m", "wrist_rel_shoulder_m")


def _motion(spec: str, seconds: float | None, seed: int, session: int, kinematics):
    """An ArmMotion from ``FILE`` (NPZ) or ``synthetic:KIND``, cut to ``seconds``."""
    from twin.body.motion import ArmMotion, load_motion_npz

    if spec.startswith("synthetic:"):
        from twin.mocap.synthetic import MOTION_KINDS, RATE_HZ, generate_session

        kind = spec.split(":", 1)[1]
        if kind not in MOTION_KINDS:
            raise InputFormatError(
                f"--motion {spec!r}: unknown kind {kind!r}, choose from {MOTION_KINDS}"
            )
        motion_seed = seeds.derive(seed, "motion", session)
        n = max(3, round((seconds if seconds is not None else 60.0) * RATE_HZ))
        motion = generate_session(kind, n, motion_seed, kinematics)
        motion.source["motion_seed"] = motion_seed
        return motion
    path = Path(spec)
    if not path.is_file():
        raise InputFormatError(f"--motion {spec!r}: no such file (or use synthetic:KIND)")
    motion = load_motion_npz(path)
    if seconds is not None:
        keep = motion.t_s - motion.t_s[0] <= seconds + 1e-9
        if keep.sum() < 3:
            raise InputFormatError(f"{path}: fewer than 3 frames within --seconds {seconds}")
        motion = ArmMotion(
            t_s=motion.t_s[keep],
            arm_q_rad=motion.arm_q_rad[keep],
            co_contraction=motion.co_contraction[keep],
            source={**motion.source, "file": str(path)},
            girdle_offset_rad=None
            if motion.girdle_offset_rad is None
            else motion.girdle_offset_rad[keep],
        )
    return motion


def _profile(name: str):
    from twin.body.profile import PAPER_PROFILES

    if name not in PAPER_PROFILES:
        raise InputFormatError(f"--profile {name!r}: choose from {sorted(PAPER_PROFILES)}")
    return PAPER_PROFILES[name]


@app.command()
def simulate(
    motion: str = typer.Option(
        ..., help=f"ArmMotion NPZ file, or synthetic:KIND ({'/'.join(MOTION_KINDS)})."
    ),
    seconds: float = typer.Option(
        None, help="Length (s): of the synthetic motion, or cut of the file."
    ),
    session: int = typer.Option(0, help="Session number: the device is re-donned every session."),
    seed: int = typer.Option(
        0, help="Seed of donning, noise (and synthetic motion), with the session."
    ),
    out: Path = typer.Option(..., help="Output NPZ."),
    profile: str = typer.Option(
        "train",
        help=f"Wearer: a paper profile ({', '.join(PAPER_PROFILES)}): its fit and muscle "
        "strength on MyoArm's body (the transfer users' scaled bodies: twin.reproduce.users).",
    ),
    device_seed: int = typer.Option(0, help="The physical device (part-to-part sensor gains)."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
    donning: Path = typer.Option(
        None,
        help="Replay a recorded donning (JSON: a donning record, or a run's meta with one) "
        "instead of drawing the session's.",
    ),
) -> None:
    """Simulate one session: counts (frames x 32) and the elbow/wrist labels, to an NPZ."""
    from twin.fmg.device import SimulatedFsrDevice
    from twin.fmg.donning import load_donning_values

    seeds.check_seed(seed)
    seeds.check_seed(device_seed, "--device-seed")
    checks.count(session, "--session", minimum=0)
    if seconds is not None:
        checks.positive(seconds, "--seconds")
    check_output_path(out, "--out")
    # A motion file is read and checked before the device model is built (seconds, not
    # the minute building MyoArm takes on a loaded machine).
    from_file = (
        None if motion.startswith("synthetic:") else _motion(motion, seconds, seed, session, None)
    )
    donning_values = None if donning is None else load_donning_values(donning)[0]
    device = SimulatedFsrDevice(profile=_profile(profile), device_seed=device_seed)
    fit = None
    if donning_values is not None:
        fit = device.replay_donning(donning_values, session=session, seed=seed, where=str(donning))
    arm_motion = (
        from_file
        if from_file is not None
        else _motion(motion, seconds, seed, session, device.kinematics)
    )
    rec = device.record(arm_motion, session=session, seed=seed, donning=fit)
    meta = {
        "seed": seed,
        "session": session,
        "device_seed": device_seed,
        "motion": arm_motion.source,
        "donning": rec.donning.record(),
        "donning_replayed_from": None if donning is None else str(donning),
    }
    atomic_save_npz(
        out,
        t=rec.frames.t_s,
        seq=rec.frames.seq,
        counts=rec.frames.counts,
        status=rec.frames.status,
        button_force_n=rec.force_n,
        elbow_rel_shoulder_m=rec.labels["elbow_rel_shoulder_m"],
        wrist_rel_shoulder_m=rec.labels["wrist_rel_shoulder_m"],
        seed=np.array(seed),
        session=np.array(session),
        meta_json=np.array(json.dumps(meta, default=float)),
    )
    c = rec.frames.counts
    if as_json:
        summary = {"out": str(out), "frames": len(c), "channels": int(c.shape[1])}
        typer.echo(
            json.dumps(
                {**summary, "counts_min": int(c.min()), "counts_max": int(c.max()), **meta},
                default=float,
            )
        )
        return
    typer.echo(f"wrote {out}: {len(c)} frames x {c.shape[1]} channels, counts {c.min()}..{c.max()}")


def load_simulation(path: Path) -> dict[str, np.ndarray]:
    """Read a ``twin fmg simulate`` NPZ (no pickle), checking its keys and shapes.

    Raises:
        InputFormatError: missing file, missing keys or inconsistent shapes.
    """
    path = Path(path)
    data = read_npz(path, "an FMG simulation NPZ")
    missing = [k for k in SIMULATE_KEYS if k not in data]
    if missing:
        raise InputFormatError(f"{path}: not an FMG simulation, missing keys {missing}")
    n = len(data["t"])
    if data["counts"].shape != (n, 32):
        raise InputFormatError(
            f"{path}: counts has shape {data['counts'].shape}, expected ({n}, 32)"
        )
    return data


@app.command()
def plot(
    file: Path = typer.Argument(..., help="NPZ written by `twin fmg simulate`."),
    out: Path = typer.Option(..., help="Output PNG."),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
) -> None:
    """32 count traces and a heatmap of the mean counts on the sensor layout."""
    from twin.fmg.plots import recording_figure

    data = load_simulation(file)
    recording_figure(data["t"], data["counts"], out, title=f"{file.name}: FSR counts over time (s)")
    if as_json:
        typer.echo(json.dumps({"file": str(file), "out": str(out), "frames": len(data["t"])}))
        return
    typer.echo(f"wrote {out}")


@app.command()
def report(
    out: Path = typer.Option(..., help="Output folder (report.json, report.md, figures)."),
    seed: int = typer.Option(0, help="Seed of the motion and donnings."),
    seconds: float = typer.Option(60.0, help="Length of the mixed motion for the channel ranges."),
    as_json: bool = typer.Option(False, "--json", help="Print the files written as JSON."),
) -> None:
    """Per-channel ranges and the sensitivity to pose, co-contraction and donning."""
    from twin.fmg.device import SimulatedFsrDevice
    from twin.fmg.report import donning_spec_text, write_report
    from twin.mocap.synthetic import RATE_HZ, generate_session

    seeds.check_seed(seed)
    checks.positive(seconds, "--seconds")
    device = SimulatedFsrDevice()
    motion = generate_session("mixed", round(seconds * RATE_HZ), seed, device.kinematics)
    write_report(out, motion, seed=seed, device=device)
    if as_json:
        files = {"md": str(out / "report.md"), "json": str(out / "report.json")}
        typer.echo(json.dumps({"out": str(out), "files": files, "seed": seed}))
        return
    typer.echo(donning_spec_text())
    typer.echo(f"wrote {out / 'report.md'} and {out / 'report.json'}")
