"""One thread for the small kernels of the fast path, scoped and thread-safe.

numpy's OpenBLAS would split each small matmul over every core, and torch's intra-op pool
each elementwise kernel over 32k elements (the fast path's exp over 8 x 128 x 128 scores);
on a busy machine their threads then wait for one another and a 0.3 ms forward takes
10-30 ms (measured in a trial batch: 13 ms per exp). Inside :func:`single_blas_thread` the
BLAS libraries numpy loaded and torch's intra-op pool run on one thread; the previous
settings come back when the last concurrent user leaves. The BLAS part needs
``threadpoolctl``; without it only torch is pinned (set OPENBLAS_NUM_THREADS=1 instead).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import torch

_lock = threading.Lock()
_users = 0
_saved: list[tuple[Any, int]] = []
_saved_torch_threads = 0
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
    """Runs the body with one BLAS and one torch thread (nested and concurrent uses are
    fine)."""
    global _users, _saved_torch_threads
    with _lock:
        if _users == 0:
            _saved[:] = [(lib, lib.get_num_threads()) for lib in _blas_libs()]
            for lib, _ in _saved:
                lib.set_num_threads(1)
            _saved_torch_threads = torch.get_num_threads()
            if _saved_torch_threads != 1:
                torch.set_num_threads(1)
        _users += 1
    try:
        yield
    finally:
        with _lock:
            _users -= 1
            if _users == 0:
                for lib, n in _saved:
                    lib.set_num_threads(n)
                if _saved_torch_threads != 1:
                    torch.set_num_threads(_saved_torch_threads)
