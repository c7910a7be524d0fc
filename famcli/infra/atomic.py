"""Safe outputs: built beside the target, renamed into place, never over an input or a rival's result.

* :func:`atomic_dir` / :func:`atomic_file` build an output in a temporary path
  beside the target (``.OUT.tmp-…``) and rename it into place only when
  complete; on any error or signal the temporary path is removed. Without
  ``overwrite`` the final rename never replaces anything that appeared in the
  meantime (``renameat2(RENAME_NOREPLACE)``, or an exclusive ``link``): of two
  concurrent runs to one output, the second fails with "already exists".
  With ``overwrite`` a folder is swapped in atomically (``RENAME_EXCHANGE``),
  so an older output stays whole until the new one is complete.
* Each temporary path is ``flock``-ed by its owner while it is written; one
  that nobody holds is the leftover of a killed run and is removed (with a
  note) on the next run to the same output.
* :func:`check_output` refuses an existing output (without ``overwrite``) and an
  output that is, contains or lies inside one of the inputs.
* A full disk, a read-only file system or a missing permission while writing
  the output becomes an :class:`~famcli.infra.errors.OutputError` naming the output
  and the cause (:func:`os_error_cause`).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Iterable, Iterator

try:
    import fcntl
except ImportError:  # not POSIX: no stale-temporary detection
    fcntl = None  # type: ignore[assignment]

from famcli.infra.errors import InputError, OutputError, OutputExistsError

__all__ = ["atomic_dir", "atomic_file", "check_output", "os_error_cause", "is_stream", "STDOUT"]

#: The output path that means standard output (``-o -``).
STDOUT = "-"
_STDOUT_PATHS = ("/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")
_STDERR_PATHS = ("/dev/stderr", "/dev/fd/2", "/proc/self/fd/2")


def is_stream(target: os.PathLike | str) -> bool:
    """Whether ``target`` names a stream a file output is written through, never renamed over.

    ``-`` and ``/dev/stdout`` (standard output), ``/dev/stderr``, ``/dev/fd/N``, ``/proc/self/fd/N``
    and ``/dev/null``. Any other device, FIFO or socket is no output at all (:func:`check_output`).
    """
    text = os.fspath(target)
    if text == STDOUT:
        return True
    path = os.path.abspath(text)
    return path in (*_STDOUT_PATHS, *_STDERR_PATHS, "/dev/null") or path.startswith(("/dev/fd/", "/proc/self/fd/"))


def _stdout_closed() -> bool:
    """Whether standard output is closed (``famcli … -o - >&-``): Python then has no ``sys.stdout``."""
    import sys

    stream = sys.stdout
    if stream is None:
        return True
    try:
        fd = stream.fileno()
    except (AttributeError, ValueError, OSError):  # a Python stream (a notebook's, a test's): open
        return False
    try:
        os.fstat(fd)
    except OSError:
        return True
    return False


def _stream_name(target: os.PathLike | str) -> str:
    text = os.fspath(target)
    return "standard output" if text == STDOUT or os.path.abspath(text) in _STDOUT_PATHS else text


def _write_through(tmp: Path, target: Path) -> None:
    """Copy the finished temporary file into the stream ``target`` (standard output, a pipe, /dev/null)."""
    import sys

    data = tmp.read_bytes()
    text = os.fspath(target)
    path = os.path.abspath(text)
    to_stdout = text == STDOUT or path in _STDOUT_PATHS
    if to_stdout and _stdout_closed():
        raise OutputError("cannot write standard output: it is closed (nothing was written)")
    stream = sys.stdout if to_stdout else sys.stderr if path in _STDERR_PATHS else None
    try:
        if stream is not None:
            stream.flush()
            buffer = getattr(stream, "buffer", None)
            if buffer is not None:
                buffer.write(data)
                buffer.flush()
            else:  # a text stream without bytes (a notebook's, a test's): the output is text (CSV, JSON)
                stream.write(data.decode("utf-8"))
                stream.flush()
            return
        with open(target, "ab") as fh:  # a pipe, /dev/null: appending is writing; never truncate what the shell opened
            fh.write(data)
    except OSError as exc:  # a closed pipe, a full disk behind the redirection
        cause = os_error_cause(exc) or ("the reader closed it" if isinstance(exc, BrokenPipeError) else exc.strerror)
        raise OutputError(f"cannot write {_stream_name(target)}: {cause}") from None

# Causes of an OSError that lie in the user's environment, not in famcli.
_CAUSES = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large for the file-size limit (ulimit -f) or the file system",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENAMETOOLONG: "file name too long",
    errno.ELOOP: "too many levels of symbolic links",
}
# A temporary path younger than this is never taken for a leftover (its owner may not hold its lock yet).
_STALE_AFTER_S = 2.0


def os_error_cause(exc: BaseException) -> str | None:
    """The user-environment cause of an OSError (no space, read-only, permission …), else None."""
    return _CAUSES.get(getattr(exc, "errno", None)) if isinstance(exc, OSError) else None


# -- checks ------------------------------------------------------------------------------------------


def _real(path: os.PathLike | str) -> Path:
    """The real path (after symlinks; a looping link stays as it is, never an exception)."""
    return Path(os.path.realpath(path))


def _relation(output: Path, source: Path) -> str | None:
    """How an output path stands to an input path: 'is', 'contains', 'lies inside', or None."""
    out, src = _real(output), _real(source)  # after symlinks
    if out == src or (out.exists() and src.exists() and os.path.samefile(out, src)):
        return "is"
    if out in src.parents:
        return "contains"
    if src in out.parents:
        return "lies inside"
    return None


#: How deep into an input folder :func:`_linked_inputs` looks for links: a dataset's frames/, a bag's files.
_LINK_SCAN_DEPTH = 2
#: At most this many entries are looked at per input folder (an input that is a whole disk stays cheap).
_LINK_SCAN_ENTRIES = 200_000


def _linked_inputs(folder: Path) -> list[tuple[Path, Path]]:
    """(link, real path) of every symbolic link in ``folder`` (two levels deep) that leads out of it.

    A run reading ``folder`` reads what those links point to, so an output must not replace
    that either: ``ln -s ~/victim.png DS/frames/a.png; famcli score … DS -o ~/victim.png``.
    """
    root_real = _real(folder)
    found: list[tuple[Path, Path]] = []
    seen = 0
    level = [folder]
    for _depth in range(_LINK_SCAN_DEPTH):
        below = []
        for d in level:
            try:
                with os.scandir(d) as it:
                    for entry in it:
                        seen += 1
                        if seen > _LINK_SCAN_ENTRIES:
                            return found
                        if entry.is_symlink():
                            real = _real(entry.path)
                            if real != root_real and root_real not in real.parents and real.exists():
                                found.append((Path(entry.path), real))
                        elif entry.is_dir(follow_symlinks=False):
                            below.append(Path(entry.path))
            except OSError:  # unreadable: the reader will say
                continue
        level = below
    return found


def check_output(target: os.PathLike | str, overwrite: bool,
                 inputs: Iterable[os.PathLike | str | None] = (), streams: bool = False) -> None:
    """Refuse an output that cannot be written safely, before any work.

    Parameters
    ----------
    target : the output file or folder.
    overwrite : whether an existing ``target`` may be replaced.
    inputs : the files and folders the run reads (``None`` entries and paths
        that do not exist are skipped). The output must not be one of them,
        contain one or lie inside one, whatever ``overwrite`` says — after
        symlinks, and also for what links inside an input folder point to
        (the files the run reads through them).
    streams : whether ``target`` may be a stream (:func:`is_stream`: ``-`` for
        standard output, ``/dev/stdout``, ``/dev/null`` …) that a single file
        is written through (``atomic_file(..., streams=True)``). Otherwise a
        device is refused and ``-`` is a file name.

    A symbolic link is never replaced: with ``overwrite`` it is refused.

    Raises
    ------
    InputError
        The output is, contains or lies inside an input; it is a device; or its folder is missing.
    OutputExistsError
        ``target`` exists and ``overwrite`` is false.
    OutputError
        The output's folder is on a read-only file system or not writable; standard output is closed.
    """
    if streams and is_stream(target):
        if os.fspath(target) == STDOUT or os.path.abspath(os.fspath(target)) in _STDOUT_PATHS:
            if _stdout_closed():
                raise OutputError("cannot write standard output: it is closed")
        return  # written through, never renamed over (atomic_file)
    target = Path(target)
    for source in inputs:
        if source is None or not (Path(source).exists() or Path(source).is_symlink()):
            continue
        source = Path(source)
        relation = _relation(target, source)
        if relation:
            raise InputError(f"the output {target} {relation} the input {source}: "
                             "write the output outside every input")
        if source.is_dir():
            for link, real in _linked_inputs(source):
                relation = _relation(target, real)
                if relation:
                    raise InputError(f"the output {target} {relation} the input {link} (a link to {real}): "
                                     "write the output outside every input")
    if target.is_symlink() and overwrite:
        raise InputError(f"{target} is a symbolic link (to {os.readlink(target)}); famcli replaces files and "
                         "folders, never links: give the path it points to, or remove the link")
    if target.exists() and not (target.is_file() or target.is_dir()):
        # before "already exists": /dev/full or a FIFO is no output at all, and --overwrite must never
        # turn /dev/null (or a FIFO, a socket) into a regular file
        raise InputError(f"{target} is a device or special file, not an output famcli can write or replace")
    if (target.exists() or target.is_symlink()) and not overwrite:
        raise OutputExistsError(f"{target} already exists (use `overwrite` to replace it)")
    parent = target.absolute().parent
    if not parent.is_dir():
        raise InputError(f"the folder for the output {target} does not exist: {parent}")
    # Fail before the work where the folder plainly cannot take the output (writes are checked again later).
    with contextlib.suppress(OSError, AttributeError):
        if os.statvfs(parent).f_flag & os.ST_RDONLY:
            raise OutputError(f"cannot write {target}: read-only file system")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {target}: permission denied")


def _check_kind(target: Path, is_dir: bool) -> None:
    if target.exists() and target.is_dir() != is_dir:
        have, want = ("a folder", "a file") if target.is_dir() else ("a file", "a folder")
        raise OutputExistsError(f"{target} exists and is {have}, but the output is {want}: remove it or choose another output")


# -- renames -----------------------------------------------------------------------------------------

_RENAME_NOREPLACE, _RENAME_EXCHANGE, _AT_FDCWD = 1, 2, -100
try:
    _renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    _renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
except (AttributeError, OSError, TypeError):  # not Linux/glibc ≥ 2.28
    _renameat2 = None


def _rename2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False where the system or file system lacks it."""
    if _renameat2 is None:
        return False
    if _renameat2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(dst))


def _exists_error(target: Path) -> OutputExistsError:
    return OutputExistsError(f"{target} already exists (use `overwrite` to replace it)")


def _rename_noreplace(tmp: Path, target: Path) -> None:
    """Rename ``tmp`` to ``target`` unless something is there (then OutputExistsError)."""
    try:
        if _rename2(tmp, target, _RENAME_NOREPLACE):
            return
        if tmp.is_dir():
            os.rename(tmp, target)  # fails on a non-empty folder or a file
        else:
            os.link(tmp, target)  # an exclusive create: fails if target exists
            tmp.unlink()
    except (FileExistsError, IsADirectoryError, NotADirectoryError) as exc:
        raise _exists_error(target) from exc
    except OSError as exc:
        if exc.errno == errno.ENOTEMPTY:
            raise _exists_error(target) from exc
        raise


def _replace(tmp: Path, target: Path, overwrite: bool) -> None:
    # mkstemp/mkdtemp create private (0600/0700) paths; give the output the usual permissions.
    os.chmod(tmp, (0o777 if tmp.is_dir() else 0o666) & ~_umask())
    if target.is_symlink() and overwrite:  # appeared since check_output: a rename would replace the link itself
        raise InputError(f"{target} is a symbolic link; famcli replaces files and folders, never links")
    if not overwrite or not (target.exists() or target.is_symlink()):
        _rename_noreplace(tmp, target)
    elif not tmp.is_dir():
        os.replace(tmp, target)  # atomic for files
    elif _rename2(tmp, target, _RENAME_EXCHANGE):
        _discard(tmp)  # tmp now holds the old output
    else:  # no atomic swap here: move the old output aside, put the new one in, restore on failure
        old = target.with_name(f".{target.name}.old-{os.getpid()}")
        os.replace(target, old)
        try:
            os.replace(tmp, target)
        except BaseException:
            os.replace(old, target)
            raise
        if old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# -- temporary paths and their leftovers -------------------------------------------------------------


def _lock(fd: int) -> bool | None:
    """Take an exclusive lock on ``fd`` without waiting: True, False if another process holds it,
    None where the file system has no locks (then nothing is ever taken for a leftover)."""
    if fcntl is None:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError:  # e.g. ENOLCK on some network file systems
        return None
    return True


def _remove_stale(target: Path) -> None:
    """Remove ``.NAME.tmp-*`` / ``.NAME.old-*`` beside ``target`` that no running famcli holds."""
    if fcntl is None:
        return
    from famcli.infra.progress import info

    parent = target.absolute().parent
    removed, restored = [], []
    for path in sorted([*parent.glob(f".{target.name}.tmp-*"), *parent.glob(f".{target.name}.old-*")]):
        try:
            if time.time() - path.lstat().st_mtime < _STALE_AFTER_S or path.is_symlink():
                continue
            fd = os.open(path, os.O_RDONLY)
        except OSError:
            continue
        try:
            if not _lock(fd):
                continue  # a live run's (or no locks here to tell)
            if ".old-" in path.name and not (target.exists() or target.is_symlink()):
                os.replace(path, target)  # killed between moving the old output aside and renaming the new one in
                restored.append(path.name)
            elif path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
                removed.append(path.name)
            else:
                path.unlink(missing_ok=True)
                removed.append(path.name)
        except OSError:
            pass
        finally:
            os.close(fd)
    if removed:
        info(f"note: removed {len(removed)} temporary output{'s' * (len(removed) > 1)} left by an interrupted run: "
             + ", ".join(str(parent / n) for n in removed))
    if restored:
        info(f"note: restored {target} from {restored[0]}, left by an interrupted run")


@contextlib.contextmanager
def _environment_errors(target: Path, tmp: Path | None) -> Iterator[None]:
    """Turn a full disk / read-only / permission OSError about the output into an OutputError."""
    try:
        yield
    except OSError as exc:
        cause = os_error_cause(exc)
        about = Path(exc.filename).absolute() if exc.filename else None
        ours = about is None or about == target.absolute() or (
            about.parent == target.absolute().parent and about.name.startswith(f".{target.name}.")) or (
            tmp is not None and (about == tmp.absolute() or tmp.absolute() in about.parents))
        if cause is None or not ours:
            raise
        raise OutputError(f"cannot write {target}: {cause}") from exc


def _temporary(target: Path, overwrite: bool, is_dir: bool) -> tuple[Path, int]:
    check_output(target, overwrite)  # (streams are handled before: _through_stream)
    _check_kind(target, is_dir)
    _remove_stale(target)
    parent = target.absolute().parent
    with _environment_errors(target, None):
        if is_dir:
            tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=parent))
            fd = os.open(tmp, os.O_RDONLY)
        else:
            # the suffix stays last, so writers that key on it (np.savez adds .npz, OpenCV picks a codec) behave
            fd, name = tempfile.mkstemp(prefix=f".{target.name}.tmp-", suffix=target.suffix, dir=parent)
            tmp = Path(name)
    _lock(fd)
    return tmp, fd


def _discard(tmp: Path) -> None:
    if tmp.is_dir() and not tmp.is_symlink():
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def _through_stream(target: Path) -> Iterator[Path]:
    """A temporary file (in the system's temporary folder) copied into the stream ``target`` when complete."""
    fd, name = tempfile.mkstemp(prefix=".famcli-stream-", suffix=target.suffix if target.name != STDOUT else "")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        _write_through(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def _atomic(target: os.PathLike | str, overwrite: bool, is_dir: bool, streams: bool = False) -> Iterator[Path]:
    if streams and not is_dir and is_stream(target):
        with _through_stream(Path(target)) as tmp:
            yield tmp
        return
    target = Path(target)
    tmp, fd = _temporary(target, overwrite, is_dir)
    try:
        with _environment_errors(target, tmp):
            yield tmp
            _replace(tmp, target, overwrite)
        from famcli.infra.progress import debug

        debug(f"wrote {target} (renamed into place from {tmp.name})")
    except BaseException:
        _discard(tmp)
        raise
    finally:
        os.close(fd)


def atomic_dir(target: os.PathLike | str, overwrite: bool = False) -> contextlib.AbstractContextManager[Path]:
    """Yield a temporary folder beside ``target``; rename it to ``target`` on success.

    On any exception (or signal) the temporary folder is removed and ``target``
    is untouched. Raises :class:`OutputExistsError` when ``target`` exists
    without ``overwrite`` — also when it appeared while the output was built —
    and :class:`OutputError` when the disk is full, read-only or not writable.
    """
    return _atomic(target, overwrite, is_dir=True)


def atomic_file(target: os.PathLike | str, overwrite: bool = False,
                streams: bool = False) -> contextlib.AbstractContextManager[Path]:
    """Yield a temporary file path beside ``target``; rename it to ``target`` on success.

    The temporary path keeps the target's suffix. Errors as for :func:`atomic_dir`.
    With ``streams``, a ``target`` that is a stream (:func:`is_stream`: ``-``,
    ``/dev/stdout``, ``/dev/null`` …) gets the finished file's bytes written
    through it instead (the temporary file is then in the system's temporary folder).
    """
    return _atomic(target, overwrite, is_dir=False, streams=streams)
