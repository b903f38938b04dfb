"""Windows of H samples over sessions, labelled by the pose at the window's last sample.

A :class:`WindowSet` keeps the sessions' normalised samples concatenated once and an
index of (session, last sample) pairs; a batch gathers its windows by fancy indexing, so
windows are never materialised all at once. Windows end at ``H-1, H-1+stride, ...``
within each session and therefore never straddle two sessions (two donnings).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from twin.data.normalise import Normaliser, pose_of
from twin.data.session import SessionArrays

WINDOW = 128
TRAIN_STRIDE = WINDOW // 2
TEST_STRIDE = 1


@dataclass(frozen=True)
class WindowIndex:
    """Where each window lies.

    Attributes:
        session: (W,) index of the window's session in the set's session list.
        end: (W,) index of the window's last sample within its session.
        window: window length H.
    """

    session: np.ndarray
    end: np.ndarray
    window: int

    def __len__(self) -> int:
        return len(self.end)


def window_index(lengths: Sequence[int], window: int, stride: int) -> WindowIndex:
    """Windows of ``window`` samples every ``stride`` samples, per session.

    Args:
        lengths: samples per session.
        window: H.
        stride: step between consecutive windows' last samples.
    """
    if window < 1 or stride < 1:
        raise ValueError("window and stride must be positive")
    ends = [np.arange(window - 1, n, stride, dtype=np.int64) for n in lengths]
    session = [np.full(len(e), i, dtype=np.int32) for i, e in enumerate(ends)]
    return WindowIndex(
        session=np.concatenate(session) if session else np.zeros(0, np.int32),
        end=np.concatenate(ends) if ends else np.zeros(0, np.int64),
        window=window,
    )


class WindowSet:
    """Normalised windows and labels over a list of sessions.

    Args:
        sessions: the sessions (all of one split).
        normaliser: the frozen normaliser (fitted on training sessions).
        window: H.
        stride: H/2 for training, 1 for testing.
        channels: 0-based FSR channels the windows keep, in this order (all 32 when None);
            they are picked after normalising, so the normaliser stays the 32-channel one.
    """

    def __init__(
        self,
        sessions: Sequence[SessionArrays],
        normaliser: Normaliser,
        window: int = WINDOW,
        stride: int = TRAIN_STRIDE,
        channels: Sequence[int] | None = None,
    ) -> None:
        lengths = [len(s) for s in sessions]
        self.index = window_index(lengths, window, stride)
        self.offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        self.x = (
            normaliser.counts(np.concatenate([s.counts for s in sessions]))
            if sessions
            else np.zeros((0, 32), np.float32)
        )
        if channels is not None:
            self.x = np.ascontiguousarray(self.x[:, list(channels)])
        self.y = (
            normaliser.pose(np.concatenate([pose_of(s) for s in sessions]))
            if sessions
            else np.zeros((0, 6), np.float32)
        )
        self._steps = np.arange(-window + 1, 1, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.index)

    def rows(self, idx: np.ndarray, shift: np.ndarray | None = None) -> np.ndarray:
        """(B, H) rows of the concatenated samples that windows ``idx`` cover.

        Args:
            idx: window indices.
            shift: (B,) samples to move each window's end later (>= 0); a window is never
                moved past its session's last sample, so it stays within one donning.
        """
        session = self.index.session[idx]
        end = self.index.end[idx]
        if shift is not None:
            last_sample = self.offsets[session + 1] - self.offsets[session] - 1
            end = np.minimum(end + shift, last_sample)
        last = self.offsets[session] + end
        return last[:, None] + self._steps[None, :]

    def batch(
        self, idx: np.ndarray, shift: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Windows ``idx`` (ends moved later by ``shift``, see :meth:`rows`): x (B, H, C)
        float32 (C: 32 or the kept channels), normalised labels y (B, 6) float32."""
        idx = np.asarray(idx)
        rows = self.rows(idx, shift)
        return self.x[rows], self.y[rows[:, -1]]
