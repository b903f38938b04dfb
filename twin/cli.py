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
from twin.scene.cli import app as scene_app  # noqa: E402
from twin.scene.cli import demo, info  # noqa: E402

app.add_typer(scene_app, name="scene")
app.command("info")(info)
app.command("demo")(demo)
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
