"""Sources: videos, ROS bags, panoramas, BoB databases and image folders → datasets."""

from __future__ import annotations

import io
import os

from famcli.errors import InputError

__all__ = ["open_text_csv"]


def open_text_csv(path: os.PathLike | str) -> io.StringIO:
    """A user's CSV file as text (UTF-8, a byte-order mark allowed); another encoding is one clear error."""
    try:
        with open(path, "rb") as fh:
            return io.StringIO(fh.read().decode("utf-8-sig"), newline="")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text CSV file") from None
    except IsADirectoryError:
        raise InputError(f"{path} is a folder, not a CSV file") from None
