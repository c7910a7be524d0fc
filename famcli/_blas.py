"""The one BLAS-thread limiter of the package (threadpoolctl).

Many famcli products are small (texton scores, Infomax steps, per-step homing
work): waking BLAS worker threads for each costs more than it gains, and on a
loaded machine spinning threads lose 10–50× (measured). Parallelism belongs one
level up (frames, places, trials: ``jobs``).
"""

from __future__ import annotations

import contextlib

__all__ = ["one_blas_thread"]

_CONTROLLER = None


def one_blas_thread():
    """A context in which BLAS runs on one thread (~20 µs to enter once the controller exists).

    Runs as configured when threadpoolctl cannot see a BLAS library.
    """
    global _CONTROLLER
    if _CONTROLLER is None:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER = ThreadpoolController()
    if not _CONTROLLER.select(user_api="blas").lib_controllers:
        return contextlib.nullcontext()
    return _CONTROLLER.limit(limits=1, user_api="blas")
