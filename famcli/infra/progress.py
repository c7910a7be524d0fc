"""Progress, notes and warnings on stderr, through Python's :mod:`logging` (logger ``famcli``).

* :func:`progress` — a tqdm bar on stderr when stderr is a terminal. When it is not (a log file, a
  pipe, a notebook's captured stream, CI) no bar is drawn, so no ``\\r`` redraws land in the log: a
  stage writes a line every 10 s while it runs (``rotation: 120/231 places after 40 s``) and one when
  it ends (``rotation: 25 places in 3.2 s``).
* :func:`info` — a note (level INFO); :func:`debug` — detail shown by ``famcli -v`` (DEBUG);
  :func:`warn` / :func:`warn_once` — a ``Warning: …`` line (WARNING), printed above any bar.

Bars, stage lines and notes are silenced by ``famcli --quiet`` (or ``FAMCLI_QUIET=1``); warnings are
not: a warning says that a result is degenerate or incomplete, which a quiet run needs to know too.

Every message goes to the logger ``famcli``. By default its own handler writes it to stderr (as
``Warning: …`` for a warning, the bare message otherwise) and does not pass it on to the root logger;
an application that wants famcli's messages in its own logging calls :func:`use_logging`.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import threading
import time
from functools import cache
from typing import TYPE_CHECKING, Iterable, Iterator, TypeVar

if TYPE_CHECKING:
    from tqdm import tqdm

__all__ = ["progress", "set_quiet", "set_verbosity", "is_quiet", "info", "debug", "warn", "warn_once", "close_bars",
           "logger", "use_logging", "bars_enabled", "running"]

T = TypeVar("T")
_quiet = False
_warned: set = set()

#: The logger every famcli message goes through.
logger = logging.getLogger("famcli")


class _StderrHandler(logging.Handler):
    """famcli's own handler: stderr of the moment (tests and the CLI redirect it), above any progress bar."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = self.format(record)
            if record.levelno >= logging.WARNING:
                message = f"Warning: {message}"
            elif record.levelno < logging.INFO:
                message = f"debug: {message}"
            if "tqdm" in sys.modules:  # above any progress bar, not through it
                sys.modules["tqdm"].tqdm.write(message, file=sys.stderr)
            else:  # no bar was ever made (tqdm is imported with the first)
                print(message, file=sys.stderr)
        except Exception:  # pragma: no cover - as logging.StreamHandler
            self.handleError(record)


_handler = _StderrHandler()
_app_logging = False  # use_logging() was called


def _own_stderr() -> None:
    """famcli's logger as this module sets it up: enabled, its own stderr handler (once), not propagated.

    Called again per CLI run: a library configured after import (``logging.config.dictConfig``, as
    Dask's ``distributed`` does on import) may have disabled the logger or changed its handlers.
    """
    logger.disabled = False
    if not _app_logging:
        if _handler not in logger.handlers:
            logger.addHandler(_handler)
        logger.propagate = False


_own_stderr()
logger.setLevel(logging.INFO)


def use_logging() -> None:
    """Send famcli's messages to the application's logging (the root logger's handlers) instead of stderr.

    ``famcli.infra.progress.logger`` keeps its level (INFO: notes and warnings; :func:`set_verbosity` changes it);
    warnings arrive as records of level WARNING without the ``Warning:`` prefix.
    """
    global _app_logging
    _app_logging = True
    logger.removeHandler(_handler)
    logger.propagate = True


def set_quiet(quiet: bool) -> None:
    """Set the run's quietness (the CLI calls it once per command: a new run, whose warnings start afresh)."""
    global _quiet
    _quiet = bool(quiet)
    _warned.clear()


def set_verbosity(verbose: int) -> None:
    """``famcli -v``: 0 notes and warnings (INFO), 1 also famcli's debug lines, 2 also other libraries' (DEBUG)."""
    _own_stderr()
    logger.setLevel(logging.DEBUG if verbose >= 1 else logging.INFO)
    if verbose >= 2:
        logging.basicConfig(level=logging.DEBUG, stream=sys.stderr, format="debug: %(name)s: %(message)s")
        logging.getLogger().setLevel(logging.DEBUG)


def is_quiet() -> bool:
    return _quiet or os.environ.get("FAMCLI_QUIET", "").strip().lower() not in ("", "0", "false", "no", "off")


def bars_enabled() -> bool:
    """Whether progress bars are drawn: not quiet, and stderr is a terminal."""
    isatty = getattr(sys.stderr, "isatty", None)
    return not is_quiet() and bool(isatty and isatty())


class _NullStream:
    """Where an undrawn bar writes: nothing (the bar still counts, for its stage line)."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


#: Seconds between the progress lines of an undrawn bar (a log shows a long stage is alive, without redraws).
PROGRESS_LINE_INTERVAL_S = 10.0


def _plural(unit: str | None, n: int) -> str:
    unit = unit or "it"
    if n == 1 or unit == "it" or unit.endswith("s"):
        return unit
    return unit[:-1] + "ies" if unit.endswith("y") and unit[-2:-1] not in "aeiou" else unit + "s"


@cache
def _bar_class() -> type:
    """The progress bar class, made on the first bar: tqdm's import (60 ms, most of it importlib.metadata)
    is then paid only by a command that shows progress, not by ``famcli --help`` or a tab completion."""
    from tqdm import tqdm

    class _Bar(tqdm):
        """A tqdm bar that, where it is not drawn, writes a line every :data:`PROGRESS_LINE_INTERVAL_S` while its
        stage runs and says in one line what the stage did when it is closed."""

        def __init__(self, *args, stage_line: bool = False, counts: bool = True, **kwargs):
            self._stage_line = stage_line
            self._counts = counts  # False: a stage with nothing to count, whose lines give only its time
            self._last_line = self._started = time.monotonic()
            super().__init__(*args, **kwargs)

        def _maybe_line(self) -> None:
            now = time.monotonic()
            if self._stage_line and now - self._last_line >= PROGRESS_LINE_INTERVAL_S:
                self._last_line = now
                d = self.format_dict
                desc = (self.desc or '').rstrip(': ') or 'working'
                if not self._counts:
                    info(f"{desc}: running, {d['elapsed']:.0f} s")
                    return
                total = f"/{d['total']:,}" if d.get("total") else ""
                elapsed = now - self._started
                left = ""
                if d.get("total") and 0 < d["n"] < d["total"]:  # the rate so far, for what is left
                    left = f", about {elapsed * (d['total'] - d['n']) / d['n']:.0f} s left"
                info(f"{desc}: {d['n']:,}{total} {_plural(d.get('unit'), 2)} after {elapsed:.0f} s{left}")

        def update(self, n=1):
            out = super().update(n)
            self._maybe_line()
            return out

        def __iter__(self):
            if not self._stage_line or self.disable:
                yield from super().__iter__()
                return
            # undrawn: count each item (tqdm's own loop leaves n stale until it refreshes, which it never does here)
            try:
                for item in self.iterable:
                    yield item
                    self.update(1)
            finally:
                self.close()

        def close(self) -> None:
            # no stage line for a stage that stops on an exception (closed in a finally, or by close_bars)
            if getattr(self, "_stage_line", False) and not self.disable and sys.exc_info()[0] is None:
                self._stage_line = False
                d = self.format_dict
                total = f"/{d['total']:,}" if d.get("total") and d["total"] != d["n"] else ""
                desc = (self.desc or "").rstrip(": ") or "done"
                if self._counts:
                    info(f"{desc}: {d['n']:,}{total} {_plural(d.get('unit'), d['n'])} in {d['elapsed']:.1f} s")
                else:
                    info(f"{desc}: done in {d['elapsed']:.1f} s")
            super().close()

        def abandon(self) -> None:
            """Close without a stage line (the stage stopped on an error)."""
            self._stage_line = False
            self.close()

    return _Bar


def progress(iterable: Iterable[T] | None = None, desc: str = "", total: int | None = None, unit: str = "it") -> tqdm:
    """A tqdm bar on stderr: drawn on a terminal, one line when its stage ends elsewhere, nothing when quiet."""
    bar = _bar_class()
    if is_quiet():
        return bar(iterable, desc=desc, total=total, unit=unit, file=sys.stderr, disable=True, leave=False)
    if bars_enabled():
        return bar(iterable, desc=desc, total=total, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)
    # not a terminal: count without drawing (mininterval: a refresh costs nothing, but need not happen)
    return bar(iterable, desc=desc, total=total, unit=unit, file=_NullStream(), leave=False, mininterval=3600,
               stage_line=True)


@contextlib.contextmanager
def running(desc: str, tick_s: float = 1.0) -> Iterator[None]:
    """Progress for one long library call with nothing to count (a scikit-learn fit): its elapsed time.

    On a terminal a line ``DESC: 00:12`` redrawn every ``tick_s``; elsewhere the usual line every
    :data:`PROGRESS_LINE_INTERVAL_S` (``DESC: running, 20 s``) and ``DESC: done in 31.2 s`` at the end.
    The call itself is left alone: a thread only reads the clock.
    """
    if is_quiet():
        yield
        return
    drawn = bars_enabled()
    bar = _bar_class()(desc=desc, total=None, file=sys.stderr if drawn else _NullStream(), leave=False,
               bar_format="{desc}: {elapsed}", stage_line=not drawn, counts=False, mininterval=tick_s)
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(tick_s):
            bar.refresh() if drawn else bar._maybe_line()

    ticker = threading.Thread(target=tick, name="famcli-progress", daemon=True)
    ticker.start()
    try:
        yield
    except BaseException:
        stop.set()
        ticker.join()
        bar.abandon()
        raise
    stop.set()
    ticker.join()
    bar.close()


def info(message: str) -> None:
    """A one-line note for the user on stderr (not shown when quiet)."""
    if not is_quiet():
        logger.info(message)


def debug(message: str) -> None:
    """A detail for ``famcli -v`` (logging level DEBUG)."""
    logger.debug(message)


def warn(message: str) -> None:
    """A ``Warning: …`` line on stderr, shown even when quiet."""
    logger.warning(message)


def warn_once(key, message: str) -> None:
    """:func:`warn`, once per ``key`` in a run (a degenerate case met by every frame is said once)."""
    if key not in _warned:
        _warned.add(key)
        warn(message)


def close_bars() -> None:
    """Close every open progress bar (without its stage line), so that a message after it starts a line of its own."""
    if "tqdm" not in sys.modules:  # no bar was ever made
        return
    for bar in list(getattr(sys.modules["tqdm"].tqdm, "_instances", ())):
        if isinstance(bar, _bar_class()):
            bar.abandon()
        else:
            bar.close()
