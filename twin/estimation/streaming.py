"""Streaming estimation at 100 Hz: one FSR frame in, the current arm pose out.

Keeps the last H frames in a ring buffer under the checkpoint's frozen normaliser and
returns None until the buffer is full. The paper-config TST (and an ensemble of them) runs
on the numpy fast path (:func:`twin.estimation.fast.fast_path`); any other model runs
eagerly with batch 1.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from twin.errors import InputFormatError
from twin.estimation.checkpoint import Checkpoint, load_checkpoint
from twin.estimation.fast import fast_path
from twin.estimation.null import NullEstimator
from twin.frames import ADC_MAX_COUNT, N_CHANNELS


@dataclass(frozen=True)
class Estimate:
    """The arm pose at the latest frame.

    Attributes:
        elbow_rel_shoulder_m: elbow centre minus shoulder centre, torso frame (m), (3,).
        wrist_rel_shoulder_m: wrist centre minus shoulder centre, torso frame (m), (3,).
        elbow_uncertainty_m: the checkpoint's validation RMSE of the elbow (m).
        wrist_uncertainty_m: the same for the wrist (m).
        region_m: radii (m) of the calibrated balls around the elbow and the wrist, (2,),
            that hold the true joints with probability ``region_level``; None when the
            checkpoint is not calibrated (``twin calibrate``).
        region_level: the regions' stated coverage (NaN without a calibration).
    """

    elbow_rel_shoulder_m: np.ndarray
    wrist_rel_shoulder_m: np.ndarray
    elbow_uncertainty_m: float
    wrist_uncertainty_m: float
    region_m: np.ndarray | None = None
    region_level: float = float("nan")


class StreamingEstimator:
    """Frame-by-frame estimator over a sliding window of H frames.

    Args:
        checkpoint: a loaded :class:`Checkpoint`, a folder, or a shipped name (``default``).
        fast: use the numpy fast path when the model is the TST (results agree with the
            eager model to ~1e-6 m).
    """

    def __init__(self, checkpoint: Checkpoint | str | Path, fast: bool = True) -> None:
        self.ckpt = (
            checkpoint if isinstance(checkpoint, Checkpoint) else load_checkpoint(checkpoint)
        )
        self.window = self.ckpt.window
        # A reduced-device checkpoint reads only its channels of the 32 in each frame.
        self._channels = np.asarray(self.ckpt.channels) if self.ckpt.channels else None
        norm = self.ckpt.normaliser
        if self._channels is not None:
            norm = dataclasses.replace(
                norm,
                counts_mean=norm.counts_mean[self._channels],
                counts_std=norm.counts_std[self._channels],
            )
        self._fast = fast_path(self.ckpt.model, norm) if fast else None
        self._ring = np.zeros((2 * self.window, N_CHANNELS), np.float64)
        self._head = 0
        self._count = 0
        unc = self.ckpt.uncertainty_m
        self._unc = (float(unc.get("elbow", np.nan)), float(unc.get("wrist", np.nan)))

    @property
    def ready(self) -> bool:
        """Whether H frames have arrived since the start or the last reset."""
        return self._count >= self.window

    def reset(self) -> None:
        """Empties the buffer (after a gap in the stream, or a re-donning)."""
        self._head = 0
        self._count = 0
        if self._fast is not None:
            self._fast.reset()

    def update(self, counts: np.ndarray) -> Estimate | None:
        """Adds one frame of 32 ADC counts; the estimate once the window is full.

        Raises:
            InputFormatError: not 32 finite counts within 0..1023.
        """
        c = np.asarray(counts)
        if c.shape != (N_CHANNELS,):
            raise InputFormatError(f"frame must hold {N_CHANNELS} counts, got shape {c.shape}")
        if not np.isfinite(c).all() or c.min() < 0 or c.max() > ADC_MAX_COUNT:
            raise InputFormatError(f"frame counts must lie in 0..{ADC_MAX_COUNT}, got {c}")
        self._count += 1
        if self._fast is not None:
            pose = self._fast.push(c if self._channels is None else c[self._channels])
            return None if pose is None else self._estimate(pose)
        i = self._head
        self._ring[i] = c
        self._ring[i + self.window] = c
        self._head = (i + 1) % self.window
        if not self.ready:
            return None
        window = self._ring[i + 1 : i + 1 + self.window]
        x_norm = self.ckpt.normaliser.counts(window)
        if self._channels is not None:
            x_norm = x_norm[:, self._channels]
        x = torch.from_numpy(np.ascontiguousarray(x_norm))[None]
        with torch.inference_mode():
            y = self.ckpt.model(x)[0].numpy()
        return self._estimate(self.ckpt.normaliser.pose_m(y))

    def _estimate(self, pose_m: np.ndarray) -> Estimate:
        p = np.asarray(pose_m, dtype=np.float64)
        cal = self.ckpt.calibration
        if cal is None:
            return Estimate(p[:3].copy(), p[3:].copy(), self._unc[0], self._unc[1])
        return Estimate(
            p[:3].copy(), p[3:].copy(), self._unc[0], self._unc[1], cal.radii_m(p), cal.level
        )


def load_streaming_estimator(name: str) -> StreamingEstimator | NullEstimator:
    """A streaming estimator by name: ``none`` (:class:`NullEstimator`), a checkpoint folder
    or a shipped checkpoint name (``default``), as ``twin replay --estimator NAME`` takes it.
    """
    if name == NullEstimator.name:
        return NullEstimator()
    return StreamingEstimator(name)
