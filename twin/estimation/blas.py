"""One BLAS thread for the small matmuls of the fast path, scoped and thread-safe.

numpy's OpenBLAS would split each small matmul over every core; on a busy machine its
threads then wait for one another and a 0.3 ms forward takes milliseconds. Inside
:func:`single_blas_thread` the BLAS libraries numpy loaded run on one thread; the previous
setting comes back when the last concurrent user leaves. Needs ``threadpoolctl``; without
it the context changes nothing (set OPENBLAS_NUM_THREADS=1 instead).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_lock = threading.Lock()
_users = 0
_saved: list[tuple[Any, int]] = []
_libs: list[Any] | None = None


def _blas_libs() -> list[Any]:
    global _libs
    if _libs is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:
            _libs = []
        else:
            _libs = list(ThreadpoolController().select(user_api="blas").lib_controllers)
    return _libs


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Runs the body with one BLAS thread (nested and concurrent uses are fine)."""
    global _users
    with _lock:
        if _users == 0:
            _saved[:] = [(lib, lib.get_num_threads()) for lib in _blas_libs()]
            for lib, _ in _saved:
                lib.set_num_threads(1)
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                for lib, n in _saved:
                    lib.set_num_threads(n)
