"""Progress bars, notes and warnings on stderr.

Bars and notes are silenced by ``famcli --quiet`` (or FAMCLI_QUIET=1); warnings are not: a warning
says that a result is degenerate or incomplete, which a quiet run needs to know too.
"""

from __future__ import annotations

import os
import sys
from typing import Iterable, TypeVar

from tqdm import tqdm

__all__ = ["progress", "set_quiet", "is_quiet", "info", "warn", "close_bars"]

T = TypeVar("T")
_quiet = False


def set_quiet(quiet: bool) -> None:
    global _quiet
    _quiet = bool(quiet)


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


def close_bars() -> None:
    """Close every open progress bar, so that a message after it starts a line of its own."""
    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()
