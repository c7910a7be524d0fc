"""Progress bars, notes and warnings on stderr.

Bars and notes are silenced by ``famcli --quiet`` (or FAMCLI_QUIET=1); warnings are not: a warning
says that a result is degenerate or incomplete, which a quiet run needs to know too.
"""

from __future__ import annotations

import os
import sys
from typing import Iterable, TypeVar

from tqdm import tqdm

__all__ = ["progress", "set_quiet", "is_quiet", "info", "warn", "warn_once", "close_bars"]

T = TypeVar("T")
_quiet = False
_warned: set = set()


def set_quiet(quiet: bool) -> None:
    """Set the run's quietness (the CLI calls it once per command: a new run, whose warnings start afresh)."""
    global _quiet
    _quiet = bool(quiet)
    _warned.clear()


def is_quiet() -> bool:
    return _quiet or os.environ.get("FAMCLI_QUIET", "") not in ("", "0")


def progress(iterable: Iterable[T] | None = None, desc: str = "", total: int | None = None, unit: str = "it") -> tqdm:
    """A tqdm bar on stderr, disabled when quiet."""
    return tqdm(iterable, desc=desc, total=total, unit=unit, file=sys.stderr, disable=is_quiet(), leave=False, dynamic_ncols=True)


def info(message: str) -> None:
    """A one-line note for the user on stderr (not shown when quiet)."""
    if not is_quiet():
        print(message, file=sys.stderr)


def warn(message: str) -> None:
    """A ``Warning: …`` line on stderr, shown even when quiet."""
    tqdm.write(f"Warning: {message}", file=sys.stderr)  # above any progress bar, not through it


def warn_once(key, message: str) -> None:
    """:func:`warn`, once per ``key`` in a run (a degenerate case met by every frame is said once)."""
    if key not in _warned:
        _warned.add(key)
        warn(message)


def close_bars() -> None:
    """Close every open progress bar, so that a message after it starts a line of its own."""
    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()
