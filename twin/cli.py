"""The ``twin`` command. Each stage keeps its own sub-commands in its package's cli.py."""

from __future__ import annotations

import sys

import typer

from twin.errors import TwinError

app = typer.Typer(
    name="twin",
    help="fmg-twin: digital twin of a force-myography arm-pose estimator for HRI.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

# --- sub-command groups (one line each; keep this block sorted) ---------------------------
from twin.data.cli import app as dataset_app  # noqa: E402
from twin.devices.cli import register as register_device_commands  # noqa: E402
from twin.env.cli import learn  # noqa: E402
from twin.estimation.cli import bench_app, calibrate, evaluate, train, tune  # noqa: E402
from twin.fmg.cli import app as fmg_app  # noqa: E402
from twin.hri.cli import app as trials_app  # noqa: E402
from twin.hri.cli import demo  # noqa: E402
from twin.mocap.cli import app as mocap_app  # noqa: E402
from twin.mocap.cli import motions_app  # noqa: E402
from twin.record.cli import view  # noqa: E402
from twin.reproduce.cli import reproduce_command  # noqa: E402
from twin.scene.cli import app as scene_app  # noqa: E402
from twin.scene.cli import info  # noqa: E402

app.add_typer(fmg_app, name="fmg")
app.add_typer(mocap_app, name="mocap")
app.add_typer(motions_app, name="motions")
app.add_typer(dataset_app, name="dataset")
app.add_typer(bench_app, name="bench")
app.command("train")(train)
app.command("evaluate")(evaluate)
app.command("calibrate")(calibrate)
app.command("tune")(tune)
app.command("learn")(learn)
app.add_typer(scene_app, name="scene")
app.add_typer(trials_app, name="trials")
app.command("info")(info)
app.command("demo")(demo)
app.command("view")(view)
app.command("reproduce")(reproduce_command)
register_device_commands(app)  # emulate-device, record-device, replay
# --- end of sub-command groups -------------------------------------------------------------


def main() -> None:
    """Console entry point: the twin's own errors become one clear line and exit code 2."""
    try:
        app()
    except TwinError as exc:
        typer.secho(f"error: {exc}", err=True, fg=typer.colors.RED)
        sys.exit(2)


if __name__ == "__main__":
    main()
