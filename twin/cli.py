"""The ``twin`` command. Each stage keeps its own sub-commands in its package's cli.py.

The root app imports a stage's cli module only when that stage's command runs: importing all
of them pulls in torch, SciPy and MuJoCo for every call (7 s idle, over a minute on a loaded
machine), which a command that only has to refuse a bad argument should not pay for.
``twin --help`` and an unknown command still load everything, to list it all.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

import typer

from twin.errors import TwinError

HELP = "fmg-twin: digital twin of a force-myography arm-pose estimator for HRI."

# --- sub-commands: name -> (module, attribute, kind); keep this block sorted by module -------
# kind "group": a Typer app added with add_typer; "command": a function; "register": a
# function that adds several commands itself (the device commands).
COMMANDS: dict[str, tuple[str, str, str]] = {
    "dataset": ("twin.data.cli", "app", "group"),
    "emulate-device": ("twin.devices.cli", "register", "register"),
    "record-device": ("twin.devices.cli", "register", "register"),
    "replay": ("twin.devices.cli", "register", "register"),
    "learn": ("twin.env.cli", "learn", "command"),
    "bench": ("twin.estimation.cli", "bench_app", "group"),
    "calibrate": ("twin.estimation.cli", "calibrate", "command"),
    "ensemble": ("twin.estimation.cli", "ensemble", "command"),
    "evaluate": ("twin.estimation.cli", "evaluate", "command"),
    "train": ("twin.estimation.cli", "train", "command"),
    "tune": ("twin.estimation.cli", "tune", "command"),
    "fmg": ("twin.fmg.cli", "app", "group"),
    "demo": ("twin.hri.cli", "demo", "command"),
    "trials": ("twin.hri.cli", "app", "group"),
    "mocap": ("twin.mocap.cli", "app", "group"),
    "motions": ("twin.mocap.cli", "motions_app", "group"),
    "view": ("twin.record.cli", "view", "command"),
    "reproduce": ("twin.reproduce.cli", "reproduce_command", "command"),
    "info": ("twin.scene.cli", "info", "command"),
    "scene": ("twin.scene.cli", "app", "group"),
}
# --- end of sub-commands ---------------------------------------------------------------------


def build_app(only: str | None = None) -> typer.Typer:
    """The root Typer app, with every sub-command or only one.

    Args:
        only: a name from ``COMMANDS`` to register alone (its module is the only one
            imported); None, or a name not in ``COMMANDS``, registers all of them.

    Returns:
        The app, ready to call.
    """
    root = typer.Typer(
        name="twin",
        help=HELP,
        no_args_is_help=True,
        add_completion=False,
        pretty_exceptions_enable=False,
    )

    # A callback keeps the root a group when one command is registered alone (Typer would
    # otherwise run that command as the whole program, dropping its name from the line).
    @root.callback()
    def _root() -> None:
        """fmg-twin: digital twin of a force-myography arm-pose estimator for HRI."""

    names = [only] if only in COMMANDS else list(COMMANDS)
    registered: set[tuple[str, str]] = set()
    for name in names:
        module_name, attribute, kind = COMMANDS[name]
        if (module_name, attribute) in registered and kind == "register":
            continue
        registered.add((module_name, attribute))
        target = getattr(importlib.import_module(module_name), attribute)
        if kind == "group":
            root.add_typer(target, name=name)
        elif kind == "register":
            target(root)  # emulate-device, record-device, replay
        else:
            root.command(name)(target)
    return root


def __getattr__(name: str) -> typer.Typer:
    """``twin.cli.app``: the whole app, built on first use (tests and ``python -m``)."""
    if name == "app":
        globals()["app"] = built = build_app()
        return built
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _command_name(argv: Sequence[str]) -> str | None:
    """The sub-command a command line names: its first word that is not an option."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return None


def main() -> None:
    """Console entry point: the twin's own errors become one clear line and exit code 2."""
    try:
        build_app(_command_name(sys.argv[1:]))()
    except TwinError as exc:
        typer.secho(f"error: {exc}", err=True, fg=typer.colors.RED)
        sys.exit(2)


if __name__ == "__main__":
    main()
