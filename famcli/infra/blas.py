"""The one BLAS-thread limiter of the package (threadpoolctl).

Many famcli products are small (texton scores, Infomax steps, per-step homing
work): waking BLAS worker threads for each costs more than it gains, and on a
loaded machine spinning threads lose 10–50× (measured). Parallelism belongs one
level up (frames, places, trials: ``jobs``).
"""

from __future__ import annotations

import contextlib

__all__ = ["one_blas_thread", "blas_threads_for", "one_blas_thread_for_calls", "blas_threads", "SMALL_PRODUCT",
           "ONE_THREAD_ANYWAY"]

#: Products below this many multiply-adds run on one BLAS thread: a thread hand-off costs more than
#: they gain at best (2× on two cores), and on a loaded machine spinning BLAS threads lose 10–20×.
SMALL_PRODUCT = 1 << 29

#: A product of at most this many multiply-adds runs on one thread whatever BLAS is set to (OpenBLAS's
#: own threshold, m·n·k ≤ 65536 × 4: its worker threads took no CPU time over 20,000 (64×64)·(64×64)
#: products, and took it from (100×24)·(24×200) up; measured for issue 14). Limiting threads around
#: such products only costs the limiter (~30 µs under load).
ONE_THREAD_ANYWAY = 1 << 18

_LIBS = None


class _OneThread:
    """Set every BLAS library to one thread, restore each one's count on exit.

    The lib controllers threadpoolctl found are kept, so entering costs two
    ctypes calls per library instead of a ``ThreadpoolController.limit``
    (which re-inspects the libraries: ~20 µs quiet, ~80 µs under load).
    """

    __slots__ = ("_saved",)

    def __enter__(self) -> "_OneThread":
        self._saved = [(lib, lib.get_num_threads()) for lib in _LIBS]
        for lib, n in self._saved:
            if n != 1:
                lib.set_num_threads(1)
        return self

    def __exit__(self, *exc) -> None:
        for lib, n in self._saved:
            if n != 1:
                lib.set_num_threads(n)


def _libs() -> list:
    global _LIBS
    if _LIBS is None:
        from threadpoolctl import ThreadpoolController

        _LIBS = list(ThreadpoolController().select(user_api="blas").lib_controllers)
    return _LIBS


def blas_threads() -> int:
    """The most threads any BLAS library is set to use now (1 when none is visible).

    Work that splits itself over threads (each on one BLAS thread) uses this
    many, so a worker whose BLAS is limited to one thread stays on one core.
    """
    return max([lib.get_num_threads() for lib in _libs()] or [1])


def one_blas_thread():
    """A context in which BLAS runs on one thread (a few µs to enter once the libraries are known).

    Runs as configured when threadpoolctl cannot see a BLAS library.
    """
    if not _libs():
        return contextlib.nullcontext()
    return _OneThread()


def blas_threads_for(multiply_adds: int):
    """One BLAS thread for a product of fewer than :data:`SMALL_PRODUCT` multiply-adds, else as configured."""
    return one_blas_thread() if multiply_adds < SMALL_PRODUCT else contextlib.nullcontext()


def one_blas_thread_for_calls(largest_call_multiply_adds: int):
    """One BLAS thread around many small products, skipped when even the largest runs on one thread anyway.

    For work split into products that are each small (whatever their total): the limiter is entered
    only when the largest single product exceeds :data:`ONE_THREAD_ANYWAY` multiply-adds.
    """
    return one_blas_thread() if largest_call_multiply_adds > ONE_THREAD_ANYWAY else contextlib.nullcontext()
