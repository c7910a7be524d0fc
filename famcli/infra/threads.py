"""famcli's one thread policy, and its thread pools for work that releases the GIL, safe across fork.

The policy is one number, the threads famcli may use: ``--threads`` on the command line, else
``$FAMCLI_THREADS``, else every pool's own default (the CPUs this process may run on). Set, it limits every
pool at once: each BLAS copy in the process (numpy's, scipy's and OpenCV's OpenBLAS), OpenMP, OpenCV's
parallel loops, famcli's own pools (they size themselves from BLAS and OpenCV), and the worker processes of
``jobs``, which share it (:func:`worker_threads`). Libraries not loaded yet, and child processes, are
limited through the variables they read when they start (``OMP_NUM_THREADS``, …).

One pool per purpose, grown on demand; a forked child (joblib/loky, multiprocessing) has none of
its parent's threads, so it forgets the pools and makes its own.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from typing import Any

__all__ = ["thread_pool", "pool_threads", "set_threads", "thread_policy", "worker_threads", "parallel_threads", "thread_report",
           "available_cpus", "THREADS_ENV"]

#: The environment variable of the thread policy.
THREADS_ENV = "FAMCLI_THREADS"
#: What the pools read when they start: OpenMP, the BLAS builds, OpenCV's parallel framework.
_POOL_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
                   "OPENCV_FOR_THREADS_NUM")

_POOLS: dict[str, ThreadPoolExecutor] = {}
_POLICY: dict[str, Any] = {}


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the system has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # macOS, Windows
        return os.cpu_count() or 1


def set_threads(n_threads: int, source: str = "set_threads") -> None:
    """Limit every thread pool of the process to ``n_threads`` (module docstring); ``source`` is recorded."""
    from famcli.infra.errors import ParameterError

    if isinstance(n_threads, bool) or not isinstance(n_threads, int) or n_threads < 1:
        raise ParameterError("n_threads", f"the threads must be a whole number of at least 1, got {n_threads!r}")
    for name in _POOL_VARIABLES:  # libraries loaded later, and child processes
        os.environ[name] = str(n_threads)
    if "numpy" in sys.modules:  # the BLAS and OpenMP copies already loaded
        from threadpoolctl import threadpool_limits

        threadpool_limits(n_threads)
    if "cv2" in sys.modules:
        sys.modules["cv2"].setNumThreads(n_threads)
    _POLICY.clear()
    _POLICY.update(threads=n_threads, source=source)


def thread_policy() -> dict[str, Any]:
    """``{"threads": n or None, "source": ...}``: the policy set, or None (each pool's default) when none is."""
    return dict(_POLICY) if _POLICY else {"threads": None, "source": "each pool's default (no --threads or "
                                                                      f"${THREADS_ENV})"}


def worker_threads(n_jobs: int) -> int | None:
    """Threads for each of ``n_jobs`` worker processes: the policy shared among them (at least 1), or None
    (the parallel backend's own share) when no policy is set."""
    n = _POLICY.get("threads")
    return None if n is None else max(1, n // max(1, int(n_jobs)))


def parallel_threads(n_jobs: int):
    """A context in which joblib's worker processes each get :func:`worker_threads` threads (loky's own share,
    the CPUs over the workers, when no policy is set)."""
    import contextlib

    share = worker_threads(n_jobs)
    if share is None:
        return contextlib.nullcontext()
    from joblib import parallel_config

    return parallel_config(backend="loky", inner_max_num_threads=share)


def thread_report() -> dict[str, Any]:
    """The policy and every pool's threads now, as run.json and ``famcli doctor`` record them."""
    report: dict[str, Any] = {"policy": thread_policy(), "cpus": available_cpus()}
    try:
        from threadpoolctl import threadpool_info

        report["libraries"] = [{"user_api": lib.get("user_api"), "internal_api": lib.get("internal_api"),
                                "num_threads": lib.get("num_threads"),
                                "file": os.path.basename(str(lib.get("filepath")))} for lib in threadpool_info()]
    except Exception:  # noqa: BLE001 — a record must never fail a run; an unreadable pool is recorded as such
        report["libraries"] = None
    report["opencv"] = sys.modules["cv2"].getNumThreads() if "cv2" in sys.modules else None
    return report


def pool_threads() -> int:
    """Threads for one of famcli's own pools now: the policy's number, else the CPUs this process may run on."""
    n = _POLICY.get("threads")
    return max(1, min(int(n), available_cpus()) if n is not None else available_cpus())


def thread_pool(name: str, n_threads: int) -> ThreadPoolExecutor:
    """The pool ``famcli-NAME`` with at least ``n_threads`` workers (made, or remade larger, on first need)."""
    pool = _POOLS.get(name)
    if pool is None or pool._max_workers < n_threads:
        pool = _POOLS[name] = ThreadPoolExecutor(max_workers=n_threads, thread_name_prefix=f"famcli-{name}")
    return pool


def _forget_pools() -> None:
    _POOLS.clear()


os.register_at_fork(after_in_child=_forget_pools)
