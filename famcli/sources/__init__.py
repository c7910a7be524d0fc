"""Sources: videos, ROS bags, panoramas, BoB databases and image folders → datasets."""

from __future__ import annotations

import io
import math
import os
from typing import Iterator

from famcli.infra.errors import InputError, ParameterError
from famcli.camera import aspect_change
from famcli.infra.progress import warn

__all__ = ["open_text_csv", "csv_header", "csv_rows", "csv_number", "aspect_change", "warn_unknown_columns",
           "check_position_m", "check_unique_stems"]


def open_text_csv(path: os.PathLike | str) -> io.StringIO:
    """A user's CSV file as text (UTF-8, a byte-order mark allowed); another encoding is one clear error."""
    try:
        with open(path, "rb") as fh:
            return io.StringIO(fh.read().decode("utf-8-sig"), newline="")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text CSV file") from None
    except IsADirectoryError:
        raise InputError(f"{path} is a folder, not a CSV file") from None


def csv_number(text: str | None, where: str, required: bool = False) -> float:
    """A number from a user's CSV cell: finite, or an :class:`InputError` naming ``where`` (file, row, column).

    An empty cell is NaN ("not given"), or an error when ``required``. The text
    ``nan``, ``inf`` or ``1e999`` is an error: it is no position, time or angle.
    """
    text = (text or "").strip()
    if text == "":
        if required:
            raise InputError(f"{where}: empty (a number is needed)")
        return float("nan")
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {text!r} is not a finite number")
    return value


def warn_unknown_columns(path: os.PathLike | str, header: list[str], known, effect: str = "ignored") -> list[str]:
    """Warn, listing them, about the columns of a user's CSV that famcli does not read (a misspelt
    ``heading_deg`` would otherwise vanish); return them."""
    unknown = [h for h in header if h and h not in set(known)]
    if unknown:
        s, names, listed = "s" * (len(unknown) > 1), ", ".join(repr(u) for u in unknown), ", ".join(known)
        warn(f"{path}: unknown column{s} {names} ({effect}; known: {listed})")
    return unknown


def check_position_m(xy, param: str = "at") -> None:
    """Refuse a position that is not two finite numbers of metres (library parameter ``param``)."""
    if xy is not None and not (len(xy) == 2 and all(math.isfinite(float(v)) for v in xy)):
        raise ParameterError(param, f"`{param}` must be two finite numbers of metres (x, y), got "
                                    + ", ".join(f"{float(v):g}" for v in xy))


def check_unique_stems(paths, what: str) -> None:
    """Sequences are named by file stem: two inputs with one stem would merge (``what``: "videos"…)."""
    stems = [p.stem for p in paths]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise ParameterError("paths", f"two {what} share the name {dup[0]!r}: sequences are named by file stem")


def csv_header(reader, path: os.PathLike | str) -> list[str]:
    """A :class:`csv.DictReader`'s column names, stripped and set back on it; a name given twice is an error."""
    header = [h.strip() for h in (reader.fieldnames or [])]
    reader.fieldnames = header
    twice = sorted({h for h in header if h and header.count(h) > 1})
    if twice:
        raise InputError(f"{path}: the header names column {twice[0]!r} twice")
    return header


def csv_rows(reader, path: os.PathLike | str) -> Iterator[tuple[int, dict]]:
    """``(row number, row)`` of a :class:`csv.DictReader` (1 = first data row); a row longer than the header is an error."""
    for row_no, row in enumerate(reader, start=1):
        if None in row:  # DictReader's key for the fields beyond the header
            raise InputError(f"{path}: row {row_no} has more fields than the header names")
        yield row_no, row
