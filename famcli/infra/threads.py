"""Thread pools for work that releases the GIL (OpenCV kernels, one-thread BLAS products), safe across fork.

One pool per purpose, grown on demand; a forked child (joblib/loky, multiprocessing) has none of
its parent's threads, so it forgets the pools and makes its own.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

__all__ = ["thread_pool"]

_POOLS: dict[str, ThreadPoolExecutor] = {}


def thread_pool(name: str, n_threads: int) -> ThreadPoolExecutor:
    """The pool ``famcli-NAME`` with at least ``n_threads`` workers (made, or remade larger, on first need)."""
    pool = _POOLS.get(name)
    if pool is None or pool._max_workers < n_threads:
        pool = _POOLS[name] = ThreadPoolExecutor(max_workers=n_threads, thread_name_prefix=f"famcli-{name}")
    return pool


def _forget_pools() -> None:
    _POOLS.clear()


os.register_at_fork(after_in_child=_forget_pools)
