"""Atomic outputs: build beside the target in a temporary path, rename into place.

A command that fails leaves no half-written output behind.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from famcli.errors import InputError, OutputExistsError

__all__ = ["atomic_dir", "atomic_file", "check_output"]


def check_output(target: Path, overwrite: bool) -> None:
    """Refuse an existing output unless ``overwrite``; refuse a missing parent folder."""
    target = Path(target)
    if target.exists() and not overwrite:
        raise OutputExistsError(f"{target} already exists (use --overwrite to replace it)")
    parent = target.absolute().parent
    if not parent.is_dir():
        raise InputError(f"the folder for the output {target} does not exist: {parent}")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _replace(tmp: Path, target: Path) -> None:
    # mkstemp/mkdtemp create private (0600/0700) paths; give the output the usual permissions.
    os.chmod(tmp, (0o777 if tmp.is_dir() else 0o666) & ~_umask())
    if target.exists() or target.is_symlink():
        # Move the old output aside first so that the rename itself is the only switch.
        old = target.with_name(f".{target.name}.old-{os.getpid()}")
        os.replace(target, old)
        os.replace(tmp, target)
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)
    else:
        os.replace(tmp, target)


@contextlib.contextmanager
def atomic_dir(target: os.PathLike | str, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary folder beside ``target``; rename it to ``target`` on success.

    On any exception the temporary folder is removed and ``target`` is untouched.
    """
    target = Path(target)
    check_output(target, overwrite)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.absolute().parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    _replace(tmp, target)


@contextlib.contextmanager
def atomic_file(target: os.PathLike | str, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary file path beside ``target``; rename it to ``target`` on success.

    The temporary path keeps the target's suffix, so writers that key on it
    (``np.savez`` adds ``.npz``, OpenCV picks a codec) behave.
    """
    target = Path(target)
    check_output(target, overwrite)
    fd, name = tempfile.mkstemp(prefix=f".{target.stem}.tmp-", suffix=target.suffix, dir=target.absolute().parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _replace(tmp, target)
