"""Sources: videos, ROS bags, panoramas, BoB databases and image folders → datasets."""

from __future__ import annotations

import io
import math
import os

from famcli.errors import InputError

__all__ = ["open_text_csv", "csv_number"]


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
