"""Permutation importance: a permuted channel keeps its traces but loses their windows; a
model that reads one channel scores that channel and no other."""

import numpy as np
import torch
from torch import nn

from twin.data.normalise import Normaliser
from twin.data.session import SessionArrays
from twin.data.windows import WindowSet
from twin.estimation.checkpoint import Checkpoint
from twin.reproduce.importance import (
    PAPER_TABLE_II,
    PermutedWindows,
    mean_errors_mm,
    section_shares_pct,
)

H = 16


class _LastOfChannel(nn.Module):
    """Pose = the last sample of channel 5 (normalised), on every coordinate."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x[:, -1, 5:6].repeat(1, 6)


def _windows():
    rng = np.random.default_rng(0)
    n = 600
    counts = np.clip(rng.normal(500, 80, size=(n, 32)), 0, 1023).astype(np.uint16)
    norm = Normaliser(np.full(32, 500.0), np.full(32, 80.0), np.zeros(6), np.full(6, 0.01), n)
    z = (counts[:, 5] - 500.0) / 80.0 * 0.01
    pose = np.repeat(z[:, None], 3, axis=1)
    s = SessionArrays(np.arange(n) / 100.0, counts, pose, pose, {})
    return WindowSet([s], norm, H, 1), norm


def test_permuted_windows_move_one_channel_between_windows():
    ws, _ = _windows()
    order = np.random.default_rng(1).permutation(len(ws))
    pw = PermutedWindows(ws, 5, order)
    idx = np.arange(10)
    x, y = pw.batch(idx)
    x0, y0 = ws.batch(idx)
    donor, _ = ws.batch(order[idx])
    np.testing.assert_array_equal(x[:, :, 5], donor[:, :, 5])
    np.testing.assert_array_equal(np.delete(x, 5, axis=2), np.delete(x0, 5, axis=2))
    np.testing.assert_array_equal(y, y0)
    assert len(pw) == len(ws)


def test_only_the_channel_the_model_reads_is_important():
    ws, norm = _windows()
    ckpt = Checkpoint(_LastOfChannel(), "probe", 32, H, norm)
    base = mean_errors_mm(ckpt, ws)
    np.testing.assert_allclose(base, 0.0, atol=1e-6)
    order = np.random.default_rng(2).permutation(len(ws))
    hit = mean_errors_mm(ckpt, PermutedWindows(ws, 5, order))
    miss = mean_errors_mm(ckpt, PermutedWindows(ws, 6, order))
    assert (hit > 5.0).all()
    np.testing.assert_allclose(miss, 0.0, atol=1e-6)


def test_paper_table_ii_as_printed():
    assert len(PAPER_TABLE_II) == 32
    assert sum(s > 2.5 for s in PAPER_TABLE_II) == 11  # "11 ... exceeding 2.5 %"
    assert max(PAPER_TABLE_II) == PAPER_TABLE_II[31] == 13.35


def test_section_shares_count_only_positive_importance():
    score = np.array([6.0, 2.0, -4.0, 2.0])
    sections = ("harness_back", "harness_back", "arm_band", "arm_band")
    shares = section_shares_pct(score, sections)
    assert shares == {"harness_back": 80.0, "arm_band": 20.0}  # the -4 counts as 0
    assert section_shares_pct(np.zeros(2), sections[1:3]) == {"harness_back": 0.0, "arm_band": 0.0}
