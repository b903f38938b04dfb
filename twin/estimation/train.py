"""Training: phase 1 masked reconstruction (TST), phase 2 supervised MSE, early stopping.

Deterministic: torch's global seed, deterministic algorithms and a fixed thread count;
batch order and masks come from a numpy Generator seeded with the same seed. The best
epoch on the validation sessions is kept; the checkpoint records the split, the seeds,
the configuration and the metrics, and a model card says the same for people.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from twin.data.manifest import Manifest, load_session, read_manifest
from twin.data.normalise import Normaliser
from twin.data.splits import Split, split_by_session, split_by_user
from twin.data.windows import TEST_STRIDE, WindowSet
from twin.errors import DatasetError
from twin.estimation import ridge
from twin.estimation.checkpoint import Checkpoint, save_checkpoint
from twin.estimation.evaluate import pose_metrics, predict_windows
from twin.estimation.masking import geometric_masks
from twin.estimation.registry import build_model, config_dict
from twin.frames import N_CHANNELS


@dataclass(frozen=True)
class TrainConfig:
    """Training hyper-parameters (paper values where it gives them).

    Attributes:
        lr: learning rate (AdamW).
        weight_decay: AdamW weight decay.
        batch_size: windows per step.
        epochs: most supervised epochs.
        patience: supervised epochs without validation gain before stopping.
        pretrain_epochs: most masked-reconstruction epochs (models with ``reconstruct``).
        pretrain_patience: the same for phase 1.
        mask_ratio: fraction of masked entries in phase 1.
        mask_mean_length: mean masked-run length in phase 1.
        window: H.
        train_stride: stride of training windows (H/2).
        train_jitter: each epoch moves every training window's end later by a fresh random
            0 .. train_stride - 1 samples, so that over the epochs the model sees windows
            ending at every sample rather than the same one in ``train_stride``; an epoch
            keeps its size and cost.
        train_offset_sd: supervised phase only: each training window's channels get a fresh
            offset drawn from N(0, sd) in normalised units (a re-donning moves each button's
            reading level; 0: off). The reference user's sessions spread their channel means
            by a median 0.51 between sessions (docs/estimation.md).
        train_gain_sd: the same for a fresh gain 1 + N(0, sd) per window and channel (a
            re-donning also scales each button's swing: median 0.23 between sessions).
        lr_plateau_patience: supervised phase only: after this many epochs without a
            validation gain the learning rate is multiplied by ``lr_plateau_factor``
            (torch's ReduceLROnPlateau); 0: a constant learning rate (the paper states none).
        lr_plateau_factor: the factor, in (0, 1).
        val_stride: stride of validation windows (early stopping only).
        split: ``by_session`` or ``by_user``.
        n_val: validation sessions per (training) user.
        n_test: test sessions per user (by_session).
        test_users: users held out entirely (by_user).
        threads: torch threads.
        model: model hyper-parameters overriding the model's defaults.
        channels: 0-based FSR channels the model sees (a reduced device); empty: all 32.
    """

    lr: float = 1e-3
    weight_decay: float = 5e-5
    batch_size: int = 32
    epochs: int = 100
    patience: int = 8
    pretrain_epochs: int = 30
    pretrain_patience: int = 4
    mask_ratio: float = 0.15
    mask_mean_length: float = 3.0
    window: int = 128
    train_stride: int = 64
    train_jitter: bool = False
    train_offset_sd: float = 0.0
    train_gain_sd: float = 0.0
    lr_plateau_patience: int = 0
    lr_plateau_factor: float = 0.5
    val_stride: int = 16
    split: str = "by_session"
    n_val: int = 1
    n_test: int = 1
    test_users: tuple[str, ...] = ()
    threads: int = 1
    model: dict[str, Any] = field(default_factory=dict)
    channels: tuple[int, ...] = ()


EpochHook = Callable[[dict[str, float]], bool]
"""Called with an epoch's record; returns True to stop the phase (e.g. a tuner's decision)."""


def load_train_config(path: Path | None, overrides: dict[str, Any] | None = None) -> TrainConfig:
    """TrainConfig from a JSON file of any subset of its fields (``model`` a dict).

    Raises:
        DatasetError: unreadable JSON or unknown keys (names the file).
    """
    values: dict[str, Any] = {}
    if path is not None:
        try:
            values = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise DatasetError(f"{path}: not a readable JSON training config ({exc})") from exc
        if not isinstance(values, dict):
            raise DatasetError(f"{path}: a training config is a JSON object")
    values.update(overrides or {})
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise DatasetError(f"{path}: unknown training key(s) {unknown}; known: {sorted(known)}")
    for key in ("test_users", "channels"):
        if key in values:
            values[key] = tuple(values[key])
    factor = values.get("lr_plateau_factor", 0.5)
    if not (isinstance(factor, int | float) and 0.0 < factor < 1.0):
        raise DatasetError(f"{path}: lr_plateau_factor is in (0, 1), got {factor!r}")
    patience = values.get("lr_plateau_patience", 0)
    if not (isinstance(patience, int) and patience >= 0):
        raise DatasetError(f"{path}: lr_plateau_patience is an integer >= 0, got {patience!r}")
    for key in ("train_offset_sd", "train_gain_sd"):
        if key in values and not (
            isinstance(values[key], int | float) and 0.0 <= values[key] < float("inf")
        ):
            raise DatasetError(f"{path}: {key} is a finite sd >= 0, got {values[key]!r}")
    return TrainConfig(**values)


def set_determinism(seed: int, threads: int) -> None:
    """Seeds torch and pins it to deterministic kernels and ``threads`` threads."""
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(threads)


@dataclass
class Data:
    """Windows of one split, normalised with statistics of its training sessions only."""

    manifest: Manifest
    split: Split
    normaliser: Normaliser
    train: WindowSet
    val: WindowSet
    test: WindowSet


def make_split(manifest: Manifest, cfg: TrainConfig, seed: int) -> Split:
    """The split ``cfg`` asks for."""
    if cfg.split == "by_session":
        return split_by_session(manifest, cfg.n_val, cfg.n_test, seed)
    if cfg.split == "by_user":
        return split_by_user(manifest, cfg.test_users, cfg.n_val, seed)
    raise DatasetError(f"split must be by_session or by_user, got {cfg.split!r}")


def prepare_data(data_dir: Path, cfg: TrainConfig, seed: int, split: Split | None = None) -> Data:
    """Reads the dataset, splits it by session or user, fits the normaliser on train only.

    Args:
        split: the sessions per role when given (e.g. a subset of the training sessions);
            else the split ``cfg`` asks for.
    """
    manifest = read_manifest(data_dir)
    split = split if split is not None else make_split(manifest, cfg, seed)
    by_key = {e.key: e for e in manifest.sessions}

    def load(keys: tuple[str, ...]) -> list:
        return [load_session(data_dir, by_key[k]) for k in keys]

    channels = input_channels(cfg)
    train_s, val_s, test_s = load(split.train), load(split.val), load(split.test)
    normaliser = Normaliser.fit(train_s)
    data = Data(
        manifest=manifest,
        split=split,
        normaliser=normaliser,
        train=WindowSet(train_s, normaliser, cfg.window, cfg.train_stride, channels),
        val=WindowSet(val_s, normaliser, cfg.window, cfg.val_stride, channels),
        test=WindowSet(test_s, normaliser, cfg.window, TEST_STRIDE, channels),
    )
    if len(data.train) == 0:
        raise DatasetError(f"{data_dir}: the training sessions are shorter than one window")
    return data


def input_channels(cfg: TrainConfig) -> tuple[int, ...] | None:
    """The channels ``cfg`` keeps (None: all 32).

    Raises:
        DatasetError: an index outside 0..31 or a repeated one.
    """
    if not cfg.channels:
        return None
    ch = tuple(int(c) for c in cfg.channels)
    if len(set(ch)) != len(ch) or min(ch) < 0 or max(ch) >= N_CHANNELS:
        raise DatasetError(f"channels must be distinct indices in 0..{N_CHANNELS - 1}, got {ch}")
    return ch


def _epoch_batches(rng: np.random.Generator, n: int, batch_size: int) -> list[np.ndarray]:
    order = rng.permutation(n)
    return [order[i : i + batch_size] for i in range(0, n, batch_size)]


def _donning_augment(rng: np.random.Generator, x: np.ndarray, cfg: TrainConfig) -> np.ndarray:
    """x (B, H, C) with a per-window, per-channel gain and offset (constant over the window)."""
    shape = (x.shape[0], 1, x.shape[2])
    gain = 1.0 + cfg.train_gain_sd * rng.standard_normal(shape)
    offset = cfg.train_offset_sd * rng.standard_normal(shape)
    return (x * gain + offset).astype(np.float32)


def _masked_inputs(
    rng: np.random.Generator, x: np.ndarray, cfg: TrainConfig
) -> tuple[torch.Tensor, torch.Tensor]:
    b, h, c = x.shape
    mask = geometric_masks(rng, b, h, c, cfg.mask_ratio, cfg.mask_mean_length)
    return torch.from_numpy(np.where(mask, 0.0, x).astype(np.float32)), torch.from_numpy(mask)


def reconstruction_loss(
    model: nn.Module, x: torch.Tensor, masked_x: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """MSE of the reconstruction on the masked entries only (models with a pretext head)."""
    err = model.reconstruct(masked_x) - x  # type: ignore[operator]  # nn.Module.__getattr__
    return (err[mask] ** 2).mean()


@torch.no_grad()
def _val_recon_loss(model: nn.Module, val: WindowSet, cfg: TrainConfig, seed: int) -> float:
    model.eval()
    rng = np.random.default_rng(seed)  # the same masks every epoch
    total, count = 0.0, 0
    for start in range(0, len(val), 256):
        idx = np.arange(start, min(start + 256, len(val)))
        x, _ = val.batch(idx)
        mx, mask = _masked_inputs(rng, x, cfg)
        total += float(reconstruction_loss(model, torch.from_numpy(x), mx, mask)) * len(idx)
        count += len(idx)
    return total / max(count, 1)


@torch.no_grad()
def _val_pose_loss(model: nn.Module, val: WindowSet) -> float:
    model.eval()
    total = 0.0
    for start in range(0, len(val), 512):
        x, y = val.batch(np.arange(start, min(start + 512, len(val))))
        total += float(((model(torch.from_numpy(x)) - torch.from_numpy(y)) ** 2).sum())
    return total / max(len(val), 1)


def plateau_schedule(
    opt: torch.optim.Optimizer, cfg: TrainConfig
) -> torch.optim.lr_scheduler.ReduceLROnPlateau | None:
    """The learning rate times ``lr_plateau_factor`` once ``lr_plateau_patience`` epochs in
    a row bring no fall of the validation loss (stepped with it); None when off."""
    if not cfg.lr_plateau_patience:
        return None
    return torch.optim.lr_scheduler.ReduceLROnPlateau(
        opt,
        factor=cfg.lr_plateau_factor,
        patience=cfg.lr_plateau_patience - 1,  # torch cuts after more than `patience`
        threshold=0.0,  # a gain is any fall, as early stopping counts one
    )


def _fit_phase(
    model: nn.Module,
    data: Data,
    cfg: TrainConfig,
    rng: np.random.Generator,
    seed: int,
    pretrain: bool,
    progress: bool,
    on_epoch: EpochHook | None = None,
) -> dict[str, Any]:
    """One phase with early stopping on the validation sessions; keeps the best weights.

    Without validation sessions (``n_val=0``) the training loss stands in for it.
    ``on_epoch`` (a tuner's early stopping) gets each epoch's record and may stop the phase.
    """
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    plateau = plateau_schedule(opt, cfg) if not pretrain else None
    epochs = cfg.pretrain_epochs if pretrain else cfg.epochs
    patience = cfg.pretrain_patience if pretrain else cfg.patience
    has_val = len(data.val) > 0
    best = float("inf")
    best_state = {k: v.clone() for k, v in model.state_dict().items()}
    best_epoch, since_best = 0, 0
    history: list[dict[str, float]] = []
    bar = tqdm(range(epochs), desc="pretrain" if pretrain else "train", disable=not progress)
    for epoch in bar:
        t_epoch = time.perf_counter()
        model.train()
        total, count = 0.0, 0
        for idx in _epoch_batches(rng, len(data.train), cfg.batch_size):
            shift = rng.integers(0, cfg.train_stride, len(idx)) if cfg.train_jitter else None
            x, y = data.train.batch(idx, shift)
            if not pretrain and (cfg.train_offset_sd or cfg.train_gain_sd):
                x = _donning_augment(rng, x, cfg)
            if pretrain:
                mx, mask = _masked_inputs(rng, x, cfg)
                loss = reconstruction_loss(model, torch.from_numpy(x), mx, mask)
            else:
                loss = nn.functional.mse_loss(model(torch.from_numpy(x)), torch.from_numpy(y))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            count += len(idx)
        train_loss = total / count
        if has_val:
            val_loss = (
                _val_recon_loss(model, data.val, cfg, seed)
                if pretrain
                else _val_pose_loss(model, data.val)
            )
        else:
            val_loss = train_loss
        history.append(
            {
                "epoch": epoch,
                "train_loss": train_loss,
                "val_loss": val_loss,
                "seconds": time.perf_counter() - t_epoch,
                "lr": opt.param_groups[0]["lr"],
            }
        )
        if plateau is not None:
            plateau.step(val_loss)
        bar.set_postfix(train=f"{train_loss:.4f}", val=f"{val_loss:.4f}")
        if val_loss < best:
            best, best_epoch, since_best = val_loss, epoch, 0
            best_state = {k: v.clone() for k, v in model.state_dict().items()}
        else:
            since_best += 1
            if since_best >= patience:
                break
        if on_epoch is not None and on_epoch({**history[-1], "best_val_loss": best}):
            break
    model.load_state_dict(best_state)
    return {
        "best_epoch": best_epoch,
        "best_val_loss": best,
        "epochs_run": len(history),
        "history": history,
    }


def train_model(
    model_name: str,
    data_dir: Path,
    out_dir: Path,
    seed: int,
    cfg: TrainConfig | None = None,
    progress: bool = True,
    split: Split | None = None,
    on_epoch: EpochHook | None = None,
) -> tuple[Checkpoint, dict[str, Any]]:
    """Trains ``model_name`` on a dataset and writes the checkpoint to ``out_dir``.

    Args:
        model_name: registry name.
        data_dir: dataset folder (manifest + sessions).
        out_dir: checkpoint folder.
        seed: the seed of initialisation, dropout, batch order, masks and the split.
        cfg: hyper-parameters (defaults: the paper's).
        progress: progress bars.
        split: sessions per role; the split ``cfg`` asks for when None.
        on_epoch: called after every supervised epoch with its record (``epoch``,
            ``train_loss``, ``val_loss``, ``best_val_loss``); True stops training there.

    Returns:
        The checkpoint and its metrics (``val`` and, where there are test sessions, ``test``).
    """
    cfg = cfg or TrainConfig()
    set_determinism(seed, cfg.threads)
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    data = prepare_data(data_dir, cfg, seed, split)
    channels = input_channels(cfg) or ()
    n_in = len(channels) or N_CHANNELS
    model = build_model(model_name, n_in, cfg.window, cfg.model)
    phases: dict[str, Any] = {}
    if isinstance(model, ridge.Model):
        model.fit(
            data.train.batch(np.arange(i, min(i + 1024, len(data.train))))
            for i in range(0, len(data.train), 1024)
        )
    else:
        if hasattr(model, "reconstruct") and cfg.pretrain_epochs > 0:
            phases["pretrain"] = _fit_phase(model, data, cfg, rng, seed, True, progress)
        phases["supervised"] = _fit_phase(model, data, cfg, rng, seed, False, progress, on_epoch)
    model.eval()
    train_s = time.perf_counter() - t0
    metrics: dict[str, Any] = {}
    probe = Checkpoint(model, model_name, n_in, cfg.window, data.normaliser, channels=channels)
    for role in ("val", "test"):
        ws: WindowSet = getattr(data, role)
        if len(ws):
            pred, true, _ = predict_windows(probe, ws)
            metrics[role] = pose_metrics(pred, true)
    val = metrics.get("val", {})
    ckpt = Checkpoint(
        model=model,
        name=model_name,
        n_channels=n_in,
        window=cfg.window,
        normaliser=data.normaliser,
        channels=channels,
        uncertainty_m={j: val[f"{j}_rmse_mm"] / 1000.0 for j in ("elbow", "wrist") if val},
        record={
            "seed": seed,
            "data": {
                "dir": str(Path(data_dir).resolve()),
                "manifest_seed": data.manifest.seed,
                "generator": data.manifest.generator,
                "versions": data.manifest.versions,
                "sessions_sha256": {e.key: e.sha256 for e in data.manifest.sessions},
            },
            "split": json.loads(data.split.to_json()),
            "train_config": {**dataclasses.asdict(cfg), "model": config_dict(model.cfg)},
            "n_windows": {"train": len(data.train), "val": len(data.val), "test": len(data.test)},
            "phases": phases,
            "metrics": metrics,
            "train_seconds": train_s,
            "trained_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            "torch": torch.__version__,
        },
    )
    save_checkpoint(out_dir, ckpt, model_card(ckpt, phases))
    return ckpt, metrics


def model_card(ckpt: Checkpoint, phases: dict[str, Any]) -> str:
    """A short markdown card: data, split, seeds, configuration, metrics."""
    r = ckpt.record
    lines = [
        f"# Model card: {ckpt.name}",
        "",
        "Estimates the elbow and wrist positions relative to the shoulder (torso frame, m)",
        f"from windows of {ckpt.window} samples of the 32 FSR counts at 100 Hz.",
        "",
        "## Data",
        f"- dataset: `{r['data']['dir']}` (generator `{r['data']['generator']}`, "
        f"manifest seed {r['data']['manifest_seed']})",
        f"- split ({r['split']['kind']}, seed {r['split']['seed']}): "
        f"train {len(r['split']['train'])}, val {len(r['split']['val'])}, "
        f"test {len(r['split']['test'])} sessions",
        f"- windows: {r['n_windows']}",
        f"- normaliser fitted on {ckpt.normaliser.n_samples} training samples only",
        "",
        "## Training",
        f"- seed {r['seed']}, torch {r['torch']}, {r['train_seconds']:.1f} s",
        f"- config: `{json.dumps(r['train_config'], sort_keys=True)}`",
    ]
    for name, p in phases.items():
        lines.append(
            f"- {name}: best epoch {p['best_epoch']} of {p['epochs_run']}, "
            f"val loss {p['best_val_loss']:.5f}"
        )
    lines += [
        "",
        "## Metrics (mm)",
        "",
        "| split | elbow RMSE | elbow std | wrist RMSE | wrist std |",
        "|---|---|---|---|---|",
    ]
    for role, m in r["metrics"].items():
        lines.append(
            f"| {role} | {m['elbow_rmse_mm']:.1f} | {m['elbow_std_mm']:.1f} | "
            f"{m['wrist_rmse_mm']:.1f} | {m['wrist_std_mm']:.1f} |"
        )
    return "\n".join(lines) + "\n"
