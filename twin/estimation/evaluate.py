"""Offline evaluation: per-joint Euclidean errors in mm, per-axis RMSE, percentiles, speed."""

from __future__ import annotations

import itertools
import multiprocessing
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from twin.data.manifest import Manifest, load_session, read_manifest
from twin.data.normalise import Normaliser
from twin.data.windows import TEST_STRIDE, WindowSet
from twin.errors import DatasetError
from twin.estimation.calibration import Calibration, coverage, fit_calibration, save_calibration
from twin.estimation.checkpoint import Checkpoint, load_checkpoint, resolve_checkpoint
from twin.estimation.fast import FastEnsemble, FastTST, fast_path

JOINTS = ("elbow", "wrist")
AXES = ("x", "y", "z")


def pose_metrics(pred_m: np.ndarray, true_m: np.ndarray) -> dict[str, float]:
    """Errors of predicted against true poses (N, 6) = [elbow xyz, wrist xyz] in metres.

    Returns:
        ``<joint>_rmse_mm`` (root mean square of the Euclidean error), ``<joint>_mean_mm``,
        ``<joint>_std_mm`` (std of the Euclidean error), ``<joint>_p90_mm``,
        ``<joint>_<axis>_rmse_mm`` and ``n_windows``.
    """
    err_mm = (np.asarray(pred_m) - np.asarray(true_m)) * 1000.0
    out: dict[str, float] = {"n_windows": len(err_mm)}
    for j, joint in enumerate(JOINTS):
        e = err_mm[:, 3 * j : 3 * j + 3]
        dist = np.linalg.norm(e, axis=1)
        out[f"{joint}_rmse_mm"] = float(np.sqrt(np.mean(dist**2)))
        out[f"{joint}_mean_mm"] = float(dist.mean())
        out[f"{joint}_std_mm"] = float(dist.std())
        out[f"{joint}_p90_mm"] = float(np.percentile(dist, 90))
        for a, axis in enumerate(AXES):
            out[f"{joint}_{axis}_rmse_mm"] = float(np.sqrt(np.mean(e[:, a] ** 2)))
    return out


@torch.no_grad()
def predict_windows(
    ckpt: Checkpoint,
    windows: WindowSet,
    batch_size: int = 512,
    fast: bool = True,
    workers: int = 1,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Predicted and true poses in metres over all windows, and the model's seconds.

    Args:
        ckpt: the estimator.
        windows: normalised windows (the checkpoint's normaliser).
        batch_size: windows per model call.
        fast: run the TST (or an ensemble of TSTs) on the numpy fast path (eager for the
            other models).
        workers: fast path only: split the windows over this many forked processes (one
            BLAS thread each; Python threads would serialise on the GIL between the many
            small numpy calls). The predictions do not depend on it.

    Returns:
        (pred_m (W, 6), true_m (W, 6), seconds spent in the model: wall seconds of the
        parallel part when ``workers`` > 1).
    """
    ckpt.model.eval()
    n = ckpt.normaliser
    if len(windows) == 0:
        return np.zeros((0, 6)), np.zeros((0, 6)), 0.0
    run = _eager_m(ckpt)
    if fast:
        # The windows are already normalised: fold an identity counts normaliser.
        n_in = windows.x.shape[1]
        identity = Normaliser(
            counts_mean=np.zeros(n_in),
            counts_std=np.ones(n_in),
            pose_mean_m=n.pose_mean_m,
            pose_std_m=n.pose_std_m,
            n_samples=n.n_samples,
        )
        fast_tst = fast_path(ckpt.model, identity)
        if fast_tst is not None:
            if workers > 1 and len(windows) >= 2 * batch_size:
                return _predict_forked(fast_tst, windows, batch_size, workers, n)
            run = fast_tst.forward_batch
    return _predict_range(run, windows, 0, len(windows), batch_size, n)


def _predict_range(
    run: Callable[[np.ndarray], np.ndarray],
    windows: WindowSet,
    start: int,
    stop: int,
    batch_size: int,
    n: Normaliser,
) -> tuple[np.ndarray, np.ndarray, float]:
    preds, trues = [], []
    model_s = 0.0
    for first in range(start, stop, batch_size):
        x, y = windows.batch(np.arange(first, min(first + batch_size, stop)))
        t0 = time.perf_counter()
        preds.append(run(x))
        model_s += time.perf_counter() - t0
        trues.append(y)
    return np.concatenate(preds).astype(np.float64), n.pose_m(np.concatenate(trues)), model_s


# What forked workers of _predict_forked read (set before the fork, inherited, not pickled).
_forked: tuple[FastTST | FastEnsemble, WindowSet, int, Normaliser] | None = None


def _forked_part(bounds: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    if _forked is None:
        raise RuntimeError("_forked_part runs in workers forked by _predict_forked")
    fast_tst, windows, batch_size, n = _forked
    torch.set_num_threads(1)
    pred, true, _ = _predict_range(fast_tst.forward_batch, windows, *bounds, batch_size, n)
    return pred, true


def _predict_forked(
    fast_tst: FastTST | FastEnsemble,
    windows: WindowSet,
    batch_size: int,
    workers: int,
    n: Normaliser,
) -> tuple[np.ndarray, np.ndarray, float]:
    global _forked
    _forked = (fast_tst, windows, batch_size, n)
    edges = np.linspace(0, len(windows), workers + 1).astype(int)
    parts = [(int(a), int(b)) for a, b in itertools.pairwise(edges)]
    try:
        with multiprocessing.get_context("fork").Pool(workers) as pool:
            pool.map(_forked_part, [(0, 1)] * workers)  # start every worker
            t0 = time.perf_counter()
            results = pool.map(_forked_part, parts)
            model_s = time.perf_counter() - t0
    finally:
        _forked = None
    pred = np.concatenate([r[0] for r in results])
    true = np.concatenate([r[1] for r in results])
    return pred, true, model_s


def _eager_m(ckpt: Checkpoint) -> Callable[[np.ndarray], np.ndarray]:
    def run(x: np.ndarray) -> np.ndarray:
        return ckpt.normaliser.pose_m(ckpt.model(torch.from_numpy(x)).numpy())

    return run


def session_keys_for(ckpt: Checkpoint, manifest_keys: list[str], split: str) -> list[str]:
    """Which sessions of a dataset to evaluate: a role of the checkpoint's split, or all.

    Raises:
        DatasetError: the checkpoint's split names sessions this dataset lacks.
    """
    if split == "all":
        return manifest_keys
    if split not in ("train", "val", "test"):
        raise DatasetError(f"--split must be train, val, test or all, got {split!r}")
    keys = list(ckpt.record.get("split", {}).get(split, []))
    missing = sorted(set(keys) - set(manifest_keys))
    if missing or not keys:
        raise DatasetError(
            f"the checkpoint's {split} sessions {missing or keys} are not in this dataset; "
            "use --split all to evaluate every session of another dataset"
        )
    return keys


def session_windows(
    ckpt: Checkpoint, data_dir: Path, split: str
) -> tuple[Manifest, list[str], WindowSet]:
    """The dataset's manifest, the split's session keys and their stride-1 windows, normalised
    with the checkpoint's normaliser (``split`` as in :func:`evaluate_checkpoint`).

    Raises:
        DatasetError: the sessions are shorter than one window.
    """
    manifest = read_manifest(data_dir)
    by_key = {e.key: e for e in manifest.sessions}
    keys = session_keys_for(ckpt, list(by_key), split)
    sessions = [load_session(data_dir, by_key[k]) for k in keys]
    channels = ckpt.channels or None
    windows = WindowSet(sessions, ckpt.normaliser, ckpt.window, TEST_STRIDE, channels)
    if len(windows) == 0:
        raise DatasetError(f"{data_dir}: sessions {keys} are shorter than one window")
    return manifest, keys, windows


def predict_checkpoints(
    checkpoints: list[str], data_dir: Path, split: str
) -> tuple[list[str], WindowSet, np.ndarray, list[np.ndarray]]:
    """Several checkpoints' estimates on the same stride-1 windows, for comparing them.

    Args:
        checkpoints: checkpoint names or folders (the first one's ``split`` picks the
            sessions).
        data_dir: dataset folder.
        split: as in :func:`evaluate_checkpoint`.

    Returns:
        The session keys, the first checkpoint's windows, the true poses (W, 6) and each
        checkpoint's predicted poses (W, 6), in metres.

    Raises:
        DatasetError: a checkpoint reads other windows than the first (another split or
            window length).
    """
    keys: list[str] = []
    first: WindowSet | None = None
    true = np.zeros((0, 6))
    preds = []
    for spec in checkpoints:
        ckpt = load_checkpoint(spec)
        _, spec_keys, windows = session_windows(ckpt, data_dir, split)
        pred, spec_true, _ = predict_windows(ckpt, windows)
        if first is None:
            keys, first, true = spec_keys, windows, spec_true
        elif spec_true.shape != true.shape or not np.allclose(spec_true, true, atol=1e-9):
            raise DatasetError(f"{data_dir}: {spec} reads other windows than {checkpoints[0]}")
        preds.append(pred)
    if first is None:
        raise ValueError("no checkpoint to predict with")
    return keys, first, true, preds


def evaluate_checkpoint(
    checkpoint: str | Path, data_dir: Path, split: str = "test", threads: int = 1
) -> dict[str, Any]:
    """Evaluates a checkpoint on windows of stride 1 over the chosen sessions.

    Args:
        checkpoint: folder or shipped name.
        data_dir: dataset folder.
        split: ``test`` (default), ``val``, ``train`` (the checkpoint's split) or ``all``.
        threads: torch threads; the fast path (the TST) runs on this many forked
            processes of one thread each.

    Returns:
        :func:`pose_metrics` plus ``model``, ``split``, ``sessions``, ``threads``,
        ``windows_per_s`` and ``inference_ms_per_window`` (batched, model time only); for a
        calibrated checkpoint also ``coverage_95`` (share of windows whose true joints lie
        inside the 95 % regions) and ``region_radius_mm`` (mean, p95) per joint.
    """
    torch.set_num_threads(threads)
    ckpt = load_checkpoint(checkpoint)
    _, keys, windows = session_windows(ckpt, data_dir, split)
    pred, true, model_s = predict_windows(ckpt, windows, workers=threads)
    out: dict[str, Any] = {"model": ckpt.name, "split": split, "sessions": keys}
    out.update(pose_metrics(pred, true))
    if ckpt.calibration is not None:
        out.update(coverage(ckpt.calibration, pred, true))
    out["threads"] = threads
    out["windows_per_s"] = len(windows) / model_s
    out["inference_ms_per_window"] = 1000.0 * model_s / len(windows)
    return out


def calibrate_checkpoint(
    checkpoint: str | Path,
    data_dir: Path,
    split: str = "all",
    level: float = 0.95,
    donning_level: float = 0.95,
    threads: int = 1,
) -> Calibration:
    """Calibrate a checkpoint's regions on held-out donnings and save them into its folder.

    Args:
        checkpoint: folder or shipped name (its ``calibration.json`` is replaced).
        data_dir: a dataset of donnings the model was not trained on and that are not the
            ones coverage will be tested on.
        split: which of its sessions (``all``: every one).
        level: the share of a donning's windows the regions hold.
        donning_level: the share of donnings for which they do.
        threads: torch threads.

    Raises:
        DatasetError: the sessions are the checkpoint's own training data, fewer than 2, or
            too few windows.
    """
    torch.set_num_threads(threads)
    ckpt = load_checkpoint(checkpoint, with_calibration=False)  # the one being replaced
    manifest, keys, windows = session_windows(ckpt, data_dir, split)
    trained_on = set(ckpt.record.get("data", {}).get("sessions_sha256", {}).values())
    shared = sorted(e.key for e in manifest.sessions if e.key in keys and e.sha256 in trained_on)
    if shared:
        raise DatasetError(
            f"{data_dir}: sessions {shared} are in the checkpoint's training data; calibrate on "
            "new donnings (e.g. `twin dataset build` with another --seed)"
        )
    pred, true, _ = predict_windows(ckpt, windows)
    record = {
        "data": str(data_dir),
        "manifest_seed": manifest.seed,
        "sessions": keys,
        "windows": len(windows),
        "method": "split conformal over sessions of per-session error quantiles",
    }
    cal = fit_calibration(pred, true, windows.index.session, level, donning_level, record)
    save_calibration(resolve_checkpoint(checkpoint), cal)
    return cal
