"""Runs the reproductions by name, in the order their dependencies need."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from twin.errors import TwinError
from twin.reproduce import hri, importance, sensor_reduction, sessions, table_models, transfer
from twin.reproduce.context import Context, Report
from twin.reproduce.scale import get_scale

#: Experiment name -> its ``run``; ``all`` runs them in this order (the later ones reuse the
#: Transformer of ``table-models`` and the scores of ``importance``).
EXPERIMENTS: dict[str, Callable[[Context], Report]] = {
    table_models.NAME: table_models.run,
    importance.NAME: importance.run,
    sensor_reduction.NAME: sensor_reduction.run,
    sessions.NAME: sessions.run,
    transfer.NAME: transfer.run,
    hri.NAME: hri.run,
}


def experiment_names(name: str) -> list[str]:
    """The experiments ``name`` stands for (``all``: every one).

    Raises:
        TwinError: unknown name.
    """
    if name == "all":
        return list(EXPERIMENTS)
    if name not in EXPERIMENTS:
        raise TwinError(f"unknown experiment {name!r}: choose all or one of {list(EXPERIMENTS)}")
    return [name]


def reproduce(
    name: str, out: Path, scale: str = "small", seed: int = 0, progress: bool = True
) -> dict[str, dict]:
    """Runs experiment ``name`` (or ``all``) and writes NAME.md/.json/.png into ``out``.

    Args:
        name: an experiment of :data:`EXPERIMENTS` or ``all``.
        out: output folder.
        scale: ``tiny``, ``small`` or ``paper`` (:data:`twin.reproduce.scale.SCALES`).
        seed: the run's seed.
        progress: progress bars.

    Returns:
        Per experiment: its results and the wall time (``results``, ``wall_s``, ``files``).
    """
    names = experiment_names(name)
    ctx = Context(Path(out), get_scale(scale), seed, progress)
    done = {}
    for n in names:
        t0 = time.perf_counter()
        report = EXPERIMENTS[n](ctx)
        wall = time.perf_counter() - t0
        files = ctx.write(report, wall)
        done[n] = {"results": report.results, "wall_s": wall, "files": files}
    return done
