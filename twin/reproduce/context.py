"""What the experiments share: the run's scale and seed, its datasets, its trained models,
and how a result is written (NAME.md, NAME.json, PNG figures, each atomically).

The datasets and checkpoints an experiment needs are built on first use under
``OUT/_work/<scale>-seed<seed>/`` and reused by the later experiments of the same run (and
by a re-run with the same scale and seed): the importance and transfer experiments use the
Transformer that ``table-models`` trained, the sensor reduction the importance scores.
A cached item is reused only when it was made from the same sessions and configuration.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import torch

from twin.data.build import DEFAULT_GENERATOR, build_dataset, package_versions
from twin.data.manifest import read_manifest
from twin.data.splits import Split
from twin.errors import CheckpointError, DatasetError, TwinError
from twin.estimation.checkpoint import Checkpoint, load_checkpoint
from twin.estimation.train import TrainConfig, make_split, train_model
from twin.io import atomic_write_bytes, atomic_write_json
from twin.reproduce.scale import Scale

REFERENCE_USER = "train"
#: The Transformer the reproductions train is the shipped default's: its
#: ``train_config.json`` "model" (the mean read-out; docs/results.md, Table I). The
#: baselines keep their own defaults.
TRANSFORMER_MODEL: dict[str, Any] = {"norm": "batch", "readout": "mean"}


@dataclass
class Report:
    """One experiment's result, before it is written.

    Attributes:
        name: experiment name (file stem).
        title: heading of NAME.md.
        markdown: body of NAME.md (tables and notes).
        results: the numbers (NAME.json ``results``).
        config: what the experiment was asked beyond the scale (NAME.json ``config``).
        figures: PNG file name -> matplotlib figure.
    """

    name: str
    title: str
    markdown: str
    results: dict[str, Any]
    config: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)


def versions() -> dict[str, str]:
    """The versions recorded with every output."""
    return {**package_versions(), "torch": torch.__version__, "matplotlib": matplotlib.__version__}


def plus_minus(a: float | None, b: float | None) -> str:
    """A table cell ``a +/- b`` in whole units, ``-`` where there is no value."""
    return "-" if a is None else f"{a:.0f} +/- {b:.0f}"


def check_finite(x: Any, where: str) -> None:
    """Raises if ``x`` holds a NaN or an infinity (a result that is not a number).

    Raises:
        TwinError: names the key path of the first non-finite value.
    """
    if isinstance(x, float) and not math.isfinite(x):
        raise TwinError(f"{where} is {x}: the experiment produced a non-finite result")
    if isinstance(x, dict):
        for k, v in x.items():
            check_finite(v, f"{where}.{k}")
    elif isinstance(x, list | tuple):
        for i, v in enumerate(x):
            check_finite(v, f"{where}[{i}]")


class Context:
    """One reproduction run.

    Args:
        out: output folder (NAME.md/json/png; ``_work/`` for the shared datasets and models).
        scale: the sizes.
        seed: the run's seed; every dataset, split, initialisation and draw derives from it.
        progress: progress bars.
    """

    def __init__(self, out: Path, scale: Scale, seed: int, progress: bool = True) -> None:
        self.out = Path(out)
        self.scale = scale
        self.seed = int(seed)
        self.progress = progress
        self.work = self.out / "_work" / f"{scale.name}-seed{self.seed}"

    # --- data ----------------------------------------------------------------------------

    def dataset(
        self, name: str, users: tuple[str, ...], sessions: int, samples: int, generator: str
    ) -> Path:
        """A dataset folder under the work folder, built unless the same one is there."""
        folder = self.work / "data" / name
        try:
            m = read_manifest(folder)
            same = (
                m.seed == self.seed
                and m.generator == generator
                and sorted(e.key for e in m.sessions)
                == sorted(f"{u}/{k}" for u in users for k in range(sessions))
                and all(e.n_samples == samples for e in m.sessions)
            )
        except (DatasetError, OSError):
            same = False
        if not same:
            build_dataset(
                folder,
                list(users),
                sessions,
                samples,
                self.seed,
                generator=generator,
                workers=1,
                progress=self.progress,
            )
        return folder

    def reference_data(self) -> Path:
        """The training participant's sessions (re-donned every session)."""
        s = self.scale
        return self.dataset(
            "reference", (REFERENCE_USER,), s.sessions, s.samples, DEFAULT_GENERATOR
        )

    def train_config(self, model_name: str = "transformer", **overrides: Any) -> TrainConfig:
        """The paper's hyper-parameters with this scale's epochs and split, for ``model_name``
        (the Transformer with the shipped default's choices, :data:`TRANSFORMER_MODEL`)."""
        s = self.scale
        base = TrainConfig(
            epochs=s.epochs,
            patience=s.patience,
            pretrain_epochs=s.pretrain_epochs,
            n_val=s.n_val,
            n_test=s.n_test,
            threads=1,
            model=dict(TRANSFORMER_MODEL) if model_name == "transformer" else {},
        )
        return dataclasses.replace(base, **overrides)

    def reference_split(self) -> Split:
        """The split of the reference dataset every experiment shares (same test sessions)."""
        return make_split(read_manifest(self.reference_data()), self.train_config(), self.seed)

    # --- models --------------------------------------------------------------------------

    def trained(
        self,
        key: str,
        model_name: str,
        cfg: TrainConfig,
        split: Split | None = None,
        seed: int | None = None,
    ) -> tuple[Checkpoint, dict[str, Any]]:
        """A model trained on the reference data (cached under ``_work/ckpt/<key>``).

        Returns:
            The checkpoint and its metrics (``val``, ``test``).
        """
        data_dir = self.reference_data()
        seed = self.seed if seed is None else int(seed)
        folder = self.work / "ckpt" / key
        split = split if split is not None else make_split(read_manifest(data_dir), cfg, seed)
        wanted = {
            "model": model_name,
            "seed": seed,
            "train_config": _plain(dataclasses.asdict(cfg)),
            "split": [list(split.train), list(split.val), list(split.test)],
            "sessions_sha256": {e.key: e.sha256 for e in read_manifest(data_dir).sessions},
        }
        stamp = folder / "reproduce.json"
        if stamp.is_file():
            try:
                if json.loads(stamp.read_text()) == wanted:
                    ckpt = load_checkpoint(folder)
                    return ckpt, ckpt.record["metrics"]
            except (json.JSONDecodeError, CheckpointError, KeyError):
                pass
        ckpt, metrics = train_model(
            model_name, data_dir, folder, seed, cfg, progress=False, split=split
        )
        atomic_write_json(stamp, wanted)
        return ckpt, metrics

    def seeded(
        self, key: str, model_name: str, cfg: TrainConfig, seed: int
    ) -> tuple[Checkpoint, dict[str, Any]]:
        """:meth:`trained` on the reference split with training seed ``seed``: the run's own
        seed caches under ``key``, another under ``key-seedN``."""
        folder = key if seed == self.seed else f"{key}-seed{seed}"
        return self.trained(folder, model_name, cfg, split=self.reference_split(), seed=seed)

    def reference_transformer(self) -> tuple[Checkpoint, dict[str, Any]]:
        """The paper-config Transformer on all training sessions (``table-models`` trains it)."""
        return self.seeded("transformer", "transformer", self.train_config(), self.seed)

    # --- output --------------------------------------------------------------------------

    def write(self, report: Report, wall_s: float) -> dict[str, Path]:
        """Writes NAME.md, NAME.json and the figures into the output folder.

        Returns:
            The written files by kind (``md``, ``json``, figure names).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        written: dict[str, Path] = {}
        for fname, fig in report.figures.items():
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
            plt.close(fig)
            atomic_write_bytes(self.out / fname, buf.getvalue())
            written[fname] = self.out / fname
        stamp = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        vers = versions()
        payload = {
            "experiment": report.name,
            "seed": self.seed,
            "scale": self.scale.to_dict(),
            "versions": vers,
            "config": report.config,
            "results": report.results,
            "figures": sorted(report.figures),
            "wall_s": round(wall_s, 1),
            "created_utc": stamp,
        }
        check_finite(payload, report.name)
        json_path = self.out / f"{report.name}.json"
        atomic_write_bytes(
            json_path, (json.dumps(payload, indent=2, allow_nan=False) + "\n").encode()
        )
        written["json"] = json_path
        vers_txt = ", ".join(f"{k} {v}" for k, v in vers.items())
        lines = [
            f"# {report.title}",
            "",
            f"Scale `{self.scale.name}` ({self.scale.n_train} training sessions x "
            f"{self.scale.samples:,} samples of the reference user), seed {self.seed}, "
            f"{wall_s:.0f} s, {stamp}. Versions: {vers_txt}.",
            f"Command: `twin reproduce {report.name} --out {self.out} --scale "
            f"{self.scale.name} --seed {self.seed}`.",
            "",
            report.markdown.rstrip(),
            "",
        ]
        lines += [f"![{f}]({f})" for f in sorted(report.figures)]
        md_path = self.out / f"{report.name}.md"
        atomic_write_bytes(md_path, ("\n".join(lines).rstrip() + "\n").encode())
        written["md"] = md_path
        return written


def _plain(d: dict) -> dict:
    """JSON round-trip (tuples to lists) so a stamp compares equal to its file."""
    return json.loads(json.dumps(d))
