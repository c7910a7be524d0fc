"""famcli's own ``.npz`` files (memories, texton dictionaries): a JSON header beside the arrays.

Every such file holds an array ``header`` (UTF-8 JSON, stored as uint8 bytes or a
0-d string array) whose ``format`` names the kind of file and whose
``format_version`` the layout. :func:`read_npz` opens a file of one expected
kind (``allow_pickle=False``) and refuses, in one line naming the file and the
field, anything else: not a zip, no header, a header that is not a JSON
mapping, another famcli kind ("… is a texton dictionary, not a memory"), an
unknown ``format_version``, non-finite numbers in the header or the stored arrays.
No size in a file is trusted: before anything is loaded, each member's size
in the zip directory must equal what its ``.npy`` header says (shape × item
size), and together they must fit in the memory available
(:func:`famcli.infra.limits.memory_limit`), so a small file cannot make famcli
allocate gigabytes.
:func:`check_header` validates the remaining fields against a small schema.
Every header also records what made the file (:func:`provenance_fields`): famcli's
version and the versions of the dependencies that can change its numbers.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from famcli.infra.errors import InputError
from famcli.infra.paths import check_readable

__all__ = ["FILE_KINDS", "read_npz", "check_header", "header_bytes", "provenance_fields", "is_count", "is_mapping", "is_optional_mapping",
           "is_number", "is_string"]

#: ``format`` value → what the file is, in words.
FILE_KINDS: dict[str, str] = {
    "famcli-memory": "a famcli memory",
    "famcli-texton-dictionary": "a famcli texton dictionary",
}


def provenance_fields() -> dict[str, Any]:
    """The header fields every famcli file records: ``famcli_version`` and ``dependencies``.

    ``dependencies`` is :func:`famcli.infra.provenance.dependency_versions` (numpy, OpenCV,
    scikit-learn, … and the BLAS): a memory or dictionary trained under other versions
    can hold other numbers, and its header says which versions made it. Not checked on
    load (a file stays readable under any versions).
    """
    import famcli
    from famcli.infra.provenance import dependency_versions

    return {"famcli_version": famcli.__version__, "dependencies": dependency_versions()}


def header_bytes(header: Mapping[str, Any]) -> np.ndarray:
    """A header as the uint8 array stored in the file (sorted-key JSON; NaN and infinities as null, which
    :func:`read_npz` would refuse as a damaged file)."""
    from famcli.infra.provenance import jsonable

    text = json.dumps(jsonable(header, nan_as_none=True), sort_keys=True, allow_nan=False)
    return np.frombuffer(text.encode("utf-8"), dtype=np.uint8)


def _header_text(arr: np.ndarray) -> str:
    if arr.dtype == np.uint8:
        return bytes(arr.ravel()).decode("utf-8")
    if arr.dtype.kind == "U" and arr.ndim == 0:
        return str(arr[()])
    raise ValueError(f"a header array of dtype {arr.dtype}")


def _member_sizes(path: Path, kind: str) -> int:
    """Bytes the arrays of the .npz at ``path`` take once loaded, from the zip directory and the .npy headers.

    Reads no array data. Raises :class:`InputError` for a member whose .npy header and zip size disagree.
    """
    total = 0
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            name = info.filename.removesuffix(".npy")
            with zf.open(info) as fh:
                version = np.lib.format.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
                else:
                    shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
                offset = fh.tell()
            if dtype.hasobject:
                raise InputError(f"{path} is not {kind}: stored array {name!r} holds Python objects")
            n_bytes = math.prod(shape) * dtype.itemsize
            if offset + n_bytes != info.file_size:
                raise InputError(f"{path} is a damaged file: stored array {name!r} says {shape} {dtype} "
                                 f"({n_bytes:,} bytes) but holds {max(0, info.file_size - offset):,} bytes")
            total += n_bytes
    return total


def _strict_json(text: str) -> Any:
    """JSON with every number finite: NaN, Infinity and numbers beyond float (1e400) are refused (ValueError)."""
    def constant(token: str) -> Any:
        raise ValueError(token)

    def number(token: str) -> float:
        value = float(token)
        if not math.isfinite(value):
            raise ValueError(token)
        return value

    return json.loads(text, parse_constant=constant, parse_float=number)


def read_npz(path: os.PathLike | str, fmt: str, version: int) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Header and arrays of a famcli file of kind ``fmt`` whose layout is ``version``.

    Raises
    ------
    InputError
        One line naming the file and what is wrong with it.
    """
    path = Path(path)
    kind = FILE_KINDS[fmt]
    bare = kind.removeprefix("a ")  # "famcli memory"
    if not path.is_file():
        raise InputError(f"{bare.removeprefix('famcli ')} file not found: {path}")
    check_readable(path)  # is_zipfile answers False for a file it may not open: "not an .npz" would be wrong
    if not zipfile.is_zipfile(path):
        raise InputError(f"{path} is not {kind}: not an .npz (zip) file")
    try:
        n_bytes = _member_sizes(path, kind)
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, zlib.error, EOFError, KeyError, NotImplementedError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{path} is not a readable {bare} (.npz): {reason}") from None
    from famcli.infra.limits import memory_limit

    limit = memory_limit()
    if limit is not None and n_bytes > limit.bytes:
        from famcli.infra.limits import format_bytes

        raise InputError(f"{path}: its arrays take {format_bytes(n_bytes)} when loaded, but {format_bytes(limit.bytes)} "
                         f"of memory is available ({limit.source})")
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            if "header" not in files:
                raise InputError(f"{path} is not {kind} (an .npz without a famcli header; it holds: "
                                 f"{', '.join(sorted(files)) or 'nothing'})")
            text = _header_text(z["header"])
            arrays = {k: z[k] for k in sorted(files - {"header"})}  # each a fresh array: no second copy
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, zlib.error, EOFError, KeyError, UnicodeDecodeError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{path} is not a readable {bare} (.npz): {reason}") from None
    try:
        header = _strict_json(text)
    except json.JSONDecodeError:
        raise InputError(f"{path} is not {kind}: its header is not JSON") from None
    except ValueError as exc:
        raise InputError(f"{path} is a damaged {bare.removeprefix('famcli ')}: its header holds {exc}, "
                         "not a finite number") from None
    if not isinstance(header, dict):
        raise InputError(f"{path} is not {kind}: its header is a JSON {type(header).__name__}, not a mapping")
    found = header.get("format")
    if found != fmt:
        if isinstance(found, str) and found in FILE_KINDS:
            raise InputError(f"{path} is {FILE_KINDS[found]}, not {kind}")
        raise InputError(f"{path} is not {kind} (its header says format {found!r})")
    v = header.get("format_version")
    if not (isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= version):
        newer = isinstance(v, int) and not isinstance(v, bool) and v > version
        raise InputError(f"{path}: header field format_version {v!r} is not a version this famcli reads "
                         f"(1..{version})" + ("; upgrade famcli" if newer else ""))
    for name, arr in arrays.items():
        if arr.dtype.kind not in "biuf":
            raise InputError(f"{path}: stored array {name!r} is not numeric (dtype {arr.dtype})")
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise InputError(f"{path}: stored array {name!r} holds NaN or infinite values (the file is damaged)")
    return header, arrays


def is_count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def is_mapping(v: Any) -> bool:
    return isinstance(v, dict)


def is_optional_mapping(v: Any) -> bool:
    return v is None or isinstance(v, dict)


def is_string(v: Any) -> bool:
    return isinstance(v, str)


def check_header(path: os.PathLike | str, header: Mapping[str, Any],
                 schema: Mapping[str, tuple[Callable[[Any], bool], str]]) -> None:
    """Each ``field: (check, wanted)`` of ``schema`` must be present and pass ``check``.

    Raises :class:`InputError` "PATH: header field F is …, not WANTED" for the first that does not.
    """
    for field, (check, wanted) in schema.items():
        if field not in header:
            raise InputError(f"{path}: header field {field} is missing (expected {wanted})")
        if not check(header[field]):
            shown = json.dumps(header[field])
            shown = shown if len(shown) <= 40 else shown[:37] + "…"
            raise InputError(f"{path}: header field {field} is {shown}, not {wanted}")
