"""The command-line conventions of docs/cli.md, held over every command of the `twin` app."""

from __future__ import annotations

import importlib
import json
import re

import numpy as np
import pytest
import typer
import typer.main
from typer.testing import CliRunner

from twin.cli import app

runner = CliRunner()

#: Commands with no result to print, and why (docs/cli.md).
NO_RESULT = {"view": "opens the Rerun viewer (or serves it); nothing to report"}
#: Commands that write what they make (to --out).
WRITERS = {
    "train",
    "tune",
    "demo",
    "ensemble",
    "reproduce",
    "record-device",
    "fmg simulate",
    "fmg plot",
    "fmg report",
    "mocap retarget",
    "motions generate",
    "dataset build",
    "scene render",
    "trials run",
}
#: Older spellings kept as aliases of --seconds.
SECONDS_ALIASES = {"--duration-s", "--max-wall-s"}


def _walk(cmd, path=()):
    if hasattr(cmd, "commands"):
        for name, sub in cmd.commands.items():
            yield from _walk(sub, (*path, name))
    else:
        yield " ".join(path), cmd


COMMANDS = dict(_walk(typer.main.get_command(app)))


def _options(cmd) -> list:
    return [p for p in cmd.params if p.param_type_name == "option"]


def _names(option) -> list[str]:
    return [*option.opts, *option.secondary_opts]


def _flags(cmd) -> set[str]:
    return {n for o in _options(cmd) for n in _names(o)}


def test_the_walk_sees_every_command():
    assert len(COMMANDS) >= 26
    assert {"replay", "trials run", "fmg simulate", "dataset build", "reproduce"} <= set(COMMANDS)
    assert set(NO_RESULT) | WRITERS <= set(COMMANDS)


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_with_a_result_has_json(name):
    cmd = COMMANDS[name]
    json_opts = [o for o in _options(cmd) if "--json" in _names(o)]
    if name in NO_RESULT:
        assert not json_opts
        return
    assert len(json_opts) == 1, f"{name}: no --json"
    (opt,) = json_opts
    assert opt.is_flag and _names(opt) == ["--json"], f"{name}: --json must be a plain flag"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_outputs_go_to_out(name):
    flags = _flags(COMMANDS[name])
    assert not flags & {"--output", "--out-dir", "--outdir", "--output-dir", "--dest"}, name
    if name in WRITERS:
        assert "--out" in flags, f"{name} writes but has no --out"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_rerun_is_one_flag(name):
    cmd = COMMANDS[name]
    rerun = [o for o in _options(cmd) if any("rerun" in n for n in _names(o))]
    for o in rerun:
        names = set(_names(o))
        assert names in ({"--rerun"}, {"--rerun", "--no-rerun"}, {"--rerun-file"}), (name, names)
        if "--rerun" in names:
            assert o.is_flag, f"{name}: --rerun must be a flag (the file: --out or --rerun-file)"
    if any("--rerun" in _names(o) for o in rerun):
        flags = _flags(cmd)
        assert "--out" in flags or "--rerun-file" in flags, f"{name}: --rerun writes where?"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_durations_are_seconds(name):
    for o in _options(COMMANDS[name]):
        names = _names(o)
        timed = [n for n in names if re.search(r"(-s$|second|duration|wall)", n)]
        if timed:
            assert names[0] == "--seconds", (name, names)
            assert set(names[1:]) <= SECONDS_ALIASES, (name, names)


def _help(cmd, option: str | None) -> str:
    if option is None:  # the first argument
        (arg,) = [p for p in cmd.params if p.param_type_name == "argument"][:1]
        return arg.help or ""
    (opt,) = [o for o in _options(cmd) if option in _names(o)]
    return opt.help or ""


def _registries():
    from policies import POLICIES
    from twin.backends import BACKENDS
    from twin.body.profile import PAPER_PROFILES
    from twin.estimation.registry import MODELS
    from twin.hri.scenarios import SCENARIOS
    from twin.mocap.synthetic import MOTION_KINDS
    from twin.paths import shipped_checkpoints
    from twin.reproduce.runner import EXPERIMENTS
    from twin.reproduce.scale import SCALES

    stream = [n for n, cls in POLICIES.items() if not cls.uses_ground_truth]
    return [
        ("trials run", "--policy", list(POLICIES)),
        ("trials run", "--scenario", list(SCENARIOS)),
        ("trials run", "--backend", list(BACKENDS)),
        ("dataset build", "--backend", list(BACKENDS)),
        ("tune", "--backend", list(BACKENDS)),
        ("replay", "--policy", stream),
        ("replay", "--estimator", ["none", *shipped_checkpoints()]),
        ("train", "--model", list(MODELS)),
        ("tune", "--model", list(MODELS)),
        ("motions generate", "--kind", list(MOTION_KINDS)),
        ("fmg simulate", "--motion", list(MOTION_KINDS)),
        ("fmg simulate", "--profile", list(PAPER_PROFILES)),
        ("reproduce", None, list(EXPERIMENTS)),
        ("reproduce", "--scale", list(SCALES)),
    ]


@pytest.mark.parametrize("name,option,choices", _registries())
def test_choices_are_the_registrys(name, option, choices):
    text = _help(COMMANDS[name], option)
    assert choices and all(c in text for c in choices), (name, option, text)


@pytest.mark.parametrize(
    "module,command,option,patch",
    [
        ("twin.hri.cli", "run", "--policy", ("policies", "POLICIES")),
        ("twin.devices.cli", "replay", "--policy", ("policies", "POLICIES")),
        ("twin.hri.cli", "run", "--scenario", ("twin.hri.scenarios", "SCENARIOS")),
        ("twin.mocap.cli", "generate", "--kind", ("twin.mocap.synthetic", "MOTION_KINDS")),
        ("twin.estimation.cli", "train", "--model", ("twin.estimation.registry", "MODELS")),
    ],
)
def test_a_new_registry_entry_shows_in_the_help(monkeypatch, module, command, option, patch):
    """The help is built from the registry: a name added to it appears without an edit."""
    owner, attr = patch
    registry = getattr(importlib.import_module(owner), attr)
    if isinstance(registry, dict):
        base = next(iter(registry.values()))
        monkeypatch.setitem(registry, "zz_probe", base)
    else:
        monkeypatch.setattr(importlib.import_module(owner), attr, (*registry, "zz_probe"))
    mod = importlib.import_module(module)
    try:
        importlib.reload(mod)
        probe = typer.Typer()
        probe.command(command)(getattr(mod, command))
        probe.command("unused")(lambda: None)  # a group, so the command is addressed by name
        result = runner.invoke(probe, [command, "--help"])
        assert result.exit_code == 0, result.output
        assert "zz_probe" in result.output
    finally:
        monkeypatch.undo()
        importlib.reload(mod)


def _json(stdout: str) -> dict:
    text = stdout.strip()
    try:
        obj = json.loads(text)
    except json.JSONDecodeError:
        obj = json.loads(text.splitlines()[-1])
    assert isinstance(obj, dict)
    return obj


def test_motions_generate_and_fmg_simulate_and_plot_print_json(tmp_path):
    motion = tmp_path / "m.npz"
    r = runner.invoke(
        app, ["motions", "generate", "--kind", "hold", "--seconds", "1", "--out", str(motion)]
    )
    assert r.exit_code == 0, r.output
    args = ["--kind", "hold", "--seconds", "1", "--out", str(motion), "--json"]
    out = _json(runner.invoke(app, ["motions", "generate", *args]).stdout)
    assert out["out"] == str(motion) and out["samples"] == 100 and out["kind"] == "hold"

    sim = tmp_path / "s.npz"
    args = ["--motion", str(motion), "--out", str(sim), "--json"]
    r = runner.invoke(app, ["fmg", "simulate", *args])
    assert r.exit_code == 0, r.output
    out = _json(r.stdout)
    with np.load(sim) as z:
        assert out["frames"] == len(z["t"]) == 100 and out["channels"] == z["counts"].shape[1]
        assert (out["counts_min"], out["counts_max"]) == (z["counts"].min(), z["counts"].max())

    png = tmp_path / "p.png"
    r = runner.invoke(app, ["fmg", "plot", str(sim), "--out", str(png), "--json"])
    assert r.exit_code == 0, r.output
    assert _json(r.stdout) == {"file": str(sim), "out": str(png), "frames": 100}
    assert png.stat().st_size > 0


def test_dataset_build_prints_json(tmp_path):
    args = ["dataset", "build", "--users", "train", "--sessions", "1", "--samples", "150"]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "d"), "--no-progress", "--json"])
    assert r.exit_code == 0, r.output
    out = _json(r.stdout)
    assert (out["sessions"], out["users"], out["samples_per_session"]) == (1, ["train"], 150)
    verify = _json(runner.invoke(app, ["dataset", "verify", str(tmp_path / "d"), "--json"]).stdout)
    assert verify["samples"] == 150


def test_device_commands_print_json(tmp_path):
    from twin.devices.emulator import EmulatorProcess

    cap = tmp_path / "cap.fmgrec"
    with EmulatorProcess(["--frames", "50", "--rate", "1000", "--json"]) as emu:
        r = runner.invoke(
            app,
            ["record-device", "--port", emu.path, "--out", str(cap), "--frames", "50", "--json"],
        )
        assert emu.wait() == 0
        assert emu.proc is not None and emu.proc.stdout is not None
        sent = json.loads(emu.proc.stdout.read().decode().strip().splitlines()[-1])
    assert r.exit_code == 0, r.output
    got = _json(r.stdout)
    assert sent["frames_sent"] == 50 == got["frames_ok"]
    assert len(r.stdout.strip().splitlines()) == 1  # one line with --json
    # --seconds and its older spelling both bound a capture.
    for flag in ("--seconds", "--duration-s"):
        with EmulatorProcess(["--rate", "100"]) as emu:
            r = runner.invoke(
                app, ["record-device", "--port", emu.path, "--out", str(cap), flag, "0.3"]
            )
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout)["wall_s"] >= 0.3


def test_every_command_is_listed_in_the_lazy_table() -> None:
    from twin.cli import COMMANDS as TABLE

    assert {path.split()[0] for path in COMMANDS} == set(TABLE)


@pytest.mark.parametrize("name", ["fmg", "dataset", "info", "scene", "replay", "mocap"])
def test_a_light_command_does_not_import_torch(name: str) -> None:
    """`twin NAME` imports only NAME's stage, so refusing a bad argument is quick (issue 20)."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from twin.cli import build_app\n"
        f"build_app({name!r})\n"
        "heavy = ('torch', 'twin.estimation.cli', 'twin.hri.cli')\n"
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_one_registered_command_keeps_its_name_on_the_command_line() -> None:
    from twin.cli import build_app

    result = runner.invoke(build_app("scene"), ["scene", "--help"])
    assert result.exit_code == 0, result.output
    assert "render" in result.output
