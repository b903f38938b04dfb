"""Checkpoints: a folder of safetensors weights, JSON config, normaliser and model card.

Layout::

    DIR/model.safetensors   the state dict (safetensors; never pickle, never torch.load)
    DIR/config.json         model name, shapes, hyper-parameters, training record, metrics
    DIR/normaliser.json     the frozen per-channel and pose statistics (training data only)
    DIR/model_card.md       what it was trained on, seeds, metrics (for people)

``--checkpoint default`` (or any bare name) resolves to ``assets/checkpoints/<name>/``.
A folder with an ``ensemble.json`` is an ensemble of such folders (:func:`make_ensemble`,
:mod:`twin.estimation.ensemble`), loaded as one checkpoint.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from twin.data.normalise import Normaliser
from twin.errors import CheckpointError
from twin.estimation.calibration import Calibration, load_calibration
from twin.estimation.ensemble import ENSEMBLE_FILE, ENSEMBLE_VERSION, MAX_MEMBERS, EnsembleModel
from twin.estimation.registry import build_model, config_dict
from twin.frames import N_CHANNELS
from twin.io import atomic_path, atomic_write_bytes, sha256_file
from twin.paths import CHECKPOINTS_DIR, shipped_checkpoints

CHECKPOINT_VERSION = 1
FILES = ("model.safetensors", "config.json", "normaliser.json")


@dataclass
class Checkpoint:
    """A loaded (or about to be saved) estimator.

    Attributes:
        model: the module, in eval mode after loading.
        name: registry name (``transformer``, ``fcnn``, ...).
        n_channels: input channels.
        window: H.
        normaliser: frozen statistics.
        uncertainty_m: per-joint validation RMSE (m), ``{"elbow": .., "wrist": ..}``.
        record: training record (seed, data, split, config, metrics, times).
        channels: the 0-based FSR channels the model reads, in input order (a reduced
            device); empty: all 32.
        calibration: the calibrated uncertainty regions (``calibration.json``, written by
            ``twin calibrate``); None for a checkpoint not calibrated yet.
    """

    model: nn.Module
    name: str
    n_channels: int
    window: int
    normaliser: Normaliser
    uncertainty_m: dict[str, float] = field(default_factory=dict)
    record: dict[str, Any] = field(default_factory=dict)
    channels: tuple[int, ...] = ()
    calibration: Calibration | None = None

    def config_json(self, weights_sha256: str | None = None) -> str:
        """The config.json contents (with the weights' digest when given)."""
        cfg = self.model.cfg  # set by registry.build_model
        digest = {} if weights_sha256 is None else {"weights_sha256": weights_sha256}
        return json.dumps(
            {
                **digest,
                "checkpoint_version": CHECKPOINT_VERSION,
                "model": self.name,
                "n_channels": self.n_channels,
                "channels": list(self.channels),
                "window": self.window,
                "params": config_dict(cfg),
                "uncertainty_m": self.uncertainty_m,
                "record": self.record,
            },
            indent=2,
            sort_keys=True,
        )


def resolve_checkpoint(spec: str | Path) -> Path:
    """A checkpoint folder from a path or a shipped name (``default``).

    Raises:
        CheckpointError: neither a folder nor a shipped name.
    """
    path = Path(spec)
    if path.is_dir():
        return path
    named = CHECKPOINTS_DIR / str(spec)
    if "/" not in str(spec) and named.is_dir():
        return named
    shipped = shipped_checkpoints(CHECKPOINTS_DIR)
    raise CheckpointError(
        f"checkpoint {str(spec)!r} is neither a folder nor a shipped name "
        f"(shipped in {CHECKPOINTS_DIR}: {shipped or 'none yet'})"
    )


def save_checkpoint(out_dir: Path, ckpt: Checkpoint, model_card: str | None = None) -> Path:
    """Writes the checkpoint files (each atomically) and returns the folder.

    Raises:
        CheckpointError: an ensemble (:func:`make_ensemble` writes its folder).
    """
    if isinstance(ckpt.model, EnsembleModel):
        raise CheckpointError("an ensemble is saved by make_ensemble, not as one model")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().contiguous().clone() for k, v in ckpt.model.state_dict().items()}
    with atomic_path(out / "model.safetensors") as tmp:
        save_file(state, str(tmp), metadata={"model": ckpt.name})
    digest = sha256_file(out / "model.safetensors")
    atomic_write_bytes(out / "config.json", (ckpt.config_json(digest) + "\n").encode())
    atomic_write_bytes(out / "normaliser.json", (ckpt.normaliser.to_json() + "\n").encode())
    if model_card is not None:
        atomic_write_bytes(out / "model_card.md", model_card.encode())
    return out


#: Largest window (samples) and width of any integer hyper-parameter a checkpoint may ask
#: for: far above any trained model, low enough that building it cannot exhaust memory.
MAX_WINDOW = 1024
MAX_PARAM = 4096


def _check_config(cfg: dict, config: Path) -> tuple[str, int, int, dict, tuple[int, ...]]:
    """The config's model, n_channels, window, params and channels, each range-checked.

    Raises:
        CheckpointError: a missing field or a value out of range (named).
    """
    try:
        name, n_channels, window = str(cfg["model"]), int(cfg["n_channels"]), int(cfg["window"])
        params = cfg["params"]
        channels = tuple(int(c) for c in cfg.get("channels", []))
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{config}: missing or malformed field ({exc})") from None
    if not isinstance(params, dict):
        raise CheckpointError(f"{config}: params must be a JSON object")
    if not 1 <= n_channels <= N_CHANNELS:
        raise CheckpointError(f"{config}: n_channels {n_channels} outside 1..{N_CHANNELS}")
    if not 1 <= window <= MAX_WINDOW:
        raise CheckpointError(f"{config}: window {window} outside 1..{MAX_WINDOW}")
    for key, value in params.items():
        if isinstance(value, str):
            # A named choice (e.g. the TST's ``norm``); the model checks it is one it has.
            if not value.isidentifier() or len(value) > 32:
                raise CheckpointError(f"{config}: params.{key} = {value!r} is not a choice name")
            continue
        values = value if isinstance(value, list) else [value]
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise CheckpointError(f"{config}: params.{key} = {value!r} is not a number")
            if not math.isfinite(v) or v < 0 or (isinstance(v, int) and v > MAX_PARAM):
                raise CheckpointError(
                    f"{config}: params.{key} = {value!r} is not a finite number in 0..{MAX_PARAM}"
                )
    if channels:
        if len(channels) != n_channels:
            raise CheckpointError(
                f"{config}: {len(channels)} channels listed for n_channels {n_channels}"
            )
        bad = [c for c in channels if not 0 <= c < N_CHANNELS]
        if bad:
            raise CheckpointError(f"{config}: channel {bad[0]} outside 0..{N_CHANNELS - 1}")
        if len(set(channels)) != len(channels):
            raise CheckpointError(f"{config}: channels {list(channels)} repeat a channel")
    return name, n_channels, window, params, channels


def load_checkpoint(spec: str | Path, with_calibration: bool = True) -> Checkpoint:
    """Loads a checkpoint folder or shipped name; the model is returned in eval mode.

    Args:
        spec: folder or shipped name.
        with_calibration: read ``calibration.json`` too (``twin calibrate``, which replaces
            it, does not).

    Raises:
        CheckpointError: a missing file, bad JSON, unknown model, or weights that do not
            match the config.
    """
    folder = resolve_checkpoint(spec)
    if (folder / ENSEMBLE_FILE).is_file():
        return _load_ensemble(folder, with_calibration)
    missing = [f for f in FILES if not (folder / f).is_file()]
    if missing:
        raise CheckpointError(f"{folder}: missing {missing}; a checkpoint holds {list(FILES)}")
    config = folder / "config.json"
    try:
        cfg = json.loads(config.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{config}: bad JSON ({exc})") from None
    if not isinstance(cfg, dict):
        raise CheckpointError(f"{config}: not a JSON object")
    if cfg.get("checkpoint_version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{config}: checkpoint_version {cfg.get('checkpoint_version')!r}, "
            f"this twin reads {CHECKPOINT_VERSION}"
        )
    name, n_channels, window, params, channels = _check_config(cfg, config)
    normaliser = Normaliser.from_json(
        (folder / "normaliser.json").read_text(), source=str(folder / "normaliser.json")
    )
    weights = folder / "model.safetensors"
    expected = cfg.get("weights_sha256")
    if expected is not None and sha256_file(weights) != expected:
        raise CheckpointError(
            f"{weights}: sha256 differs from config.json's weights_sha256: the weights were "
            "changed or damaged after the checkpoint was written"
        )
    try:
        model = build_model(name, n_channels, window, params)
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{config}: cannot build a {name!r} from {params} ({exc})") from None
    try:
        state = load_file(weights)
    except (SafetensorError, OSError) as exc:
        raise CheckpointError(f"{weights}: unreadable ({exc})") from exc
    for key, tensor in state.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise CheckpointError(f"{weights}: tensor {key!r} holds NaN or inf")
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(
            f"{folder / 'model.safetensors'}: weights do not fit a {name} with {params} ({exc})"
        ) from exc
    model.eval()
    return Checkpoint(
        model=model,
        name=name,
        n_channels=n_channels,
        window=window,
        normaliser=normaliser,
        uncertainty_m={k: float(v) for k, v in cfg.get("uncertainty_m", {}).items()},
        record=cfg.get("record", {}),
        channels=channels,
        calibration=load_calibration(folder) if with_calibration else None,
    )


def ensemble_members(folder: Path) -> list[str]:
    """The member folders (relative to ``folder``) that its ``ensemble.json`` lists.

    Raises:
        CheckpointError: bad JSON, another version, too few or too many members, or a
            member outside the folder.
    """
    path = folder / ENSEMBLE_FILE
    try:
        raw = json.loads(path.read_text())
        version, members = raw["ensemble_version"], [str(m) for m in raw["members"]]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{path}: not an ensemble ({exc!r})") from None
    if version != ENSEMBLE_VERSION:
        raise CheckpointError(
            f"{path}: ensemble_version {version!r}, this twin reads {ENSEMBLE_VERSION}"
        )
    if not 2 <= len(members) <= MAX_MEMBERS:
        raise CheckpointError(f"{path}: {len(members)} members, an ensemble has 2..{MAX_MEMBERS}")
    root = folder.resolve()
    for rel in members:
        if root not in (folder / rel).resolve().parents:
            raise CheckpointError(f"{path}: member {rel!r} is not a folder inside {folder}")
    return members


def make_ensemble(out_dir: Path, members: list[str | Path]) -> Checkpoint:
    """Write an ensemble folder (whole, or nothing): each member copied under ``members/``,
    ``ensemble.json`` and a model card; returns it loaded.

    Args:
        out_dir: a new or empty folder.
        members: member checkpoint folders or shipped names (2 or more, none an ensemble).

    Raises:
        CheckpointError: ``out_dir`` is not empty, or the members do not form an ensemble.
    """
    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise CheckpointError(f"{out}: not empty; an ensemble is written into a new folder")
    sources = [resolve_checkpoint(m) for m in members]
    names = [f"m{i}_{src.name}" for i, src in enumerate(sources)]
    rels = [f"members/{n}" for n in names]
    # Built beside the target and moved there whole: a failure leaves nothing behind.
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        for src, rel in zip(sources, rels, strict=True):
            if (src / ENSEMBLE_FILE).is_file():
                raise CheckpointError(f"{src}: an ensemble cannot be a member")
            (tmp / rel).mkdir(parents=True)
            # The member's own files, not its calibration: the ensemble calibrates whole.
            for f in (*FILES, "model_card.md"):
                if (src / f).is_file():
                    shutil.copyfile(src / f, tmp / rel / f)
        doc = {"ensemble_version": ENSEMBLE_VERSION, "members": rels}
        (tmp / ENSEMBLE_FILE).write_text(json.dumps(doc, indent=2) + "\n")
        # Members that do not fit fail here; the checkpoint holds no path, so it is the
        # one returned once the folder has moved.
        ckpt = load_checkpoint(tmp, with_calibration=False)
        card = [
            "# Model card: ensemble",
            "",
            "The mean of its members' estimates (`twin.estimation.ensemble`). Members:",
            "",
            *[f"- `{rel}`: copied from `{src}`" for rel, src in zip(rels, sources, strict=True)],
            "",
            "Each member's own card is in its folder. Calibrate the ensemble as a whole:",
            f"`twin calibrate --checkpoint {out} --data DIR`.",
            "",
        ]
        (tmp / "model_card.md").write_text("\n".join(card))
        if out.exists():
            out.rmdir()  # empty, checked above
        os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return ckpt


def _load_ensemble(folder: Path, with_calibration: bool) -> Checkpoint:
    """An ensemble folder as one checkpoint whose model is the members' mean.

    Raises:
        CheckpointError: a bad ``ensemble.json``, a member that does not load or is itself
            an ensemble, or members that do not share window, channels and normaliser.
    """
    rels = ensemble_members(folder)
    members = []
    for rel in rels:
        if (folder / rel / ENSEMBLE_FILE).is_file():
            raise CheckpointError(f"{folder / rel}: an ensemble cannot be a member")
        members.append(load_checkpoint(folder / rel, with_calibration=False))
    first = members[0]
    for rel, m in zip(rels[1:], members[1:], strict=True):
        for what, mine, theirs in (
            ("window", m.window, first.window),
            ("channels", (m.n_channels, m.channels), (first.n_channels, first.channels)),
            ("normaliser", m.normaliser.to_json(), first.normaliser.to_json()),
        ):
            if mine != theirs:
                raise CheckpointError(
                    f"{folder / ENSEMBLE_FILE}: member {rel!r} has another {what} than "
                    f"{rels[0]!r} (members are trained on the same data and split)"
                )
    # The members' split, where they agree (``twin evaluate --split test``), and every
    # session any of them trained on (``twin calibrate`` refuses those).
    splits = [m.record.get("split") for m in members]
    trained_on: dict[str, str] = {}
    for m in members:
        trained_on.update(m.record.get("data", {}).get("sessions_sha256", {}))
    record: dict[str, Any] = {
        "ensemble_members": rels,
        "data": {"sessions_sha256": trained_on},
        **({"split": splits[0]} if all(s == splits[0] for s in splits) else {}),
    }
    # A member's validation RMSE is not the ensemble's: the larger one, an upper bound.
    uncertainty = {
        j: max(float(m.uncertainty_m[j]) for m in members)
        for j in first.uncertainty_m
        if all(j in m.uncertainty_m for m in members)
    }
    return Checkpoint(
        model=EnsembleModel([m.model for m in members]).eval(),
        name="ensemble",
        n_channels=first.n_channels,
        window=first.window,
        normaliser=first.normaliser,
        uncertainty_m=uncertainty,
        record=record,
        channels=first.channels,
        calibration=load_calibration(folder) if with_calibration else None,
    )


@torch.no_grad()
def predict_m(ckpt: Checkpoint, x_norm: torch.Tensor) -> torch.Tensor:
    """Pose in metres (B, 6) for normalised windows (B, H, C)."""
    y = ckpt.model(x_norm).double()
    std = torch.from_numpy(ckpt.normaliser.pose_std_m)
    mean = torch.from_numpy(ckpt.normaliser.pose_mean_m)
    return y * std + mean
