"""The recordings' one timeline: ``time``, the trial's simulation time (s), pre-roll included.

One row per control tick (100 Hz) on it; a duration timeline rather than a tick counter, so
the viewer shows seconds. A second timeline would cost every row of every chunk 8 bytes.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

TIMELINE = "time"


def time_column(t_s: np.ndarray) -> rr.TimeColumn:
    """The ``time`` index column for rows at times ``t_s`` (s), rounded to whole ns (float
    seconds would be truncated: 0.1 s must not become 99999999 ns)."""
    ns = np.round(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64)
    return rr.TimeColumn(TIMELINE, duration=ns.astype("timedelta64[ns]"))
