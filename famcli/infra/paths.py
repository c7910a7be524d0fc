"""One path policy (docs/terminal.md, "Paths"): real paths first, then the inside-the-folder check.

Every reader of a folder (a dataset, an image folder, a BoB database) resolves symbolic links
(``os.path.realpath``) before it decides whether a file lies inside the folder, so a link cannot bring
another file of the machine in; a dangling or looping link is named (:func:`link_problem`), never
skipped in silence; a FIFO or device is said to be one (:func:`file_kind`) rather than opened.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from famcli.infra.errors import InputError

__all__ = ["is_inside_as_written", "is_under", "link_problem", "file_kind", "resolve_inside", "RealPaths",
           "check_readable"]


def is_inside_as_written(root: os.PathLike | str, rel: str) -> bool:
    """Whether ``rel`` names a path under ``root`` as written (no ``..`` out, not absolute); links not followed."""
    if not rel or os.path.isabs(rel):
        return False
    full = os.path.normpath(os.path.join(str(root), rel))
    root_s = os.path.normpath(str(root))
    return full == root_s or full.startswith(root_s + os.sep)


def is_under(real: str, root_real: str) -> bool:
    """Whether the real path ``real`` is ``root_real`` or lies below it."""
    return real == root_real or real.startswith(root_real.rstrip(os.sep) + os.sep)


def link_problem(path: os.PathLike | str) -> str | None:
    """Why ``path`` cannot be followed, in words (a dangling or looping symbolic link), else None."""
    path = os.fspath(path)
    try:
        os.path.realpath(path, strict=True)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a symbolic link that loops"
        if os.path.islink(path):
            return f"a symbolic link to {os.readlink(path)}, which does not exist"
        return None
    return None


def resolve_inside(root: os.PathLike | str, rel: str, follow_symlinks: bool = False) -> Path:
    """The real path (after symlinks) of ``rel`` under ``root``; InputError if it lies outside ``root``.

    An importer or ``merge`` copies only files that pass this check, so an edited
    file list (``../../etc/passwd``, an absolute path) or a symlink out of the
    folder cannot bring another file of the machine into a dataset. With
    ``follow_symlinks`` (the user's explicit choice) a link may lead out of the
    folder; the name itself must still stay inside it.
    """
    if not rel or os.path.isabs(rel):
        raise InputError(f"{root}: {rel!r} is not a path relative to the folder: refusing to read it")
    problem = link_problem(Path(root) / rel)
    if problem:
        raise InputError(f"{root}: {rel!r} is {problem}")
    root_real = os.path.realpath(root)
    real = os.path.realpath(os.path.join(root, rel))
    if follow_symlinks:
        if not is_inside_as_written(root, rel):
            raise InputError(f"{root}: {rel!r} points outside the folder: refusing to read it")
        return Path(real)
    if not is_under(real, root_real) or real == root_real:
        raise InputError(f"{root}: {rel!r} resolves to {real}, outside the folder: refusing to read it")
    return Path(real)


def check_readable(path: os.PathLike | str) -> None:
    """Refuse an input that exists but may not be read, before any work: ``<path>: permission denied``.

    A file must open for reading, a folder must list and be entered (``r`` and ``x``). The test is the
    operation itself, not :func:`os.access`, which answers for the real user (root: always yes) rather
    than for what this process may do. A missing path, a FIFO or a device is left to the reader to name
    (opening a FIFO would wait for a writer).
    """
    text = os.fspath(path)
    try:
        mode = os.stat(text).st_mode
    except PermissionError:  # a folder on the way may not be searched
        raise InputError(f"{text}: permission denied") from None
    except OSError:
        return
    try:
        if stat.S_ISDIR(mode):
            with os.scandir(text):
                pass
            os.stat(os.path.join(text, os.curdir))  # entering the folder needs its x bit
        elif stat.S_ISREG(mode):
            os.close(os.open(text, os.O_RDONLY))
    except PermissionError:
        raise InputError(f"{text}: permission denied") from None


def file_kind(mode: int) -> str:
    """What a non-regular file is, in words."""
    for test, word in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):
        if test(mode):
            return word
    return "a special file"


class RealPaths:
    """Real paths (after symlinks) of the files of one folder, e.g. a dataset's frames.

    The real path of each parent folder is looked up once, so a dataset of many frames costs one
    ``lstat`` per frame; compare the result with :attr:`root_real` (:func:`is_under`).
    """

    def __init__(self, root: os.PathLike | str):
        self.root = root
        self.root_real = os.path.realpath(root)
        self._parents: dict[str, str] = {}

    def real(self, rel: str) -> str:
        """The real path of ``rel`` (relative to the folder); a missing file's as if it were there."""
        full = os.path.join(str(self.root), rel)
        parent, name = os.path.split(full)
        rparent = self._parents.get(parent)
        if rparent is None:
            rparent = self._parents[parent] = os.path.realpath(parent)
        candidate = os.path.join(rparent, name)
        try:
            if not stat.S_ISLNK(os.lstat(candidate).st_mode):
                return os.path.normpath(candidate)
        except OSError:
            return os.path.normpath(candidate)  # missing: said by the caller
        return os.path.realpath(candidate)
