"""Provenance: ``run.json`` beside every output (version, command line, inputs, parameters, timings)."""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import platform
import sys
from pathlib import Path
from typing import Any, Mapping

import numpy as np

import famcli

__all__ = ["sha256_file", "sha256_tree", "run_record", "write_run_json", "command_line", "jsonable",
           "dependency_versions", "NUMERIC_DEPENDENCIES"]

#: The installed distributions whose version can change a number famcli writes: numpy (RNG, reductions),
#: SciPy (Delaunay, BLAS wrappers), OpenCV (INTER_AREA resizing, colour conversion, video decoding),
#: scikit-learn (k-means), scikit-image (the photo room's photographs), Pillow, qoi and rosbags-image
#: (image decoding), pandas (CSV number formatting). One name per line; alternatives after a "|"
#: (OpenCV ships under several distribution names).
NUMERIC_DEPENDENCIES: tuple[str, ...] = (
    "numpy", "scipy", "opencv-python-headless|opencv-python|opencv-contrib-python-headless|opencv-contrib-python",
    "scikit-learn", "scikit-image", "pillow", "pandas", "rosbags", "rosbags-image", "qoi",
)


def sha256_file(path: os.PathLike | str, chunk_bytes: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(chunk_bytes), b""):
            digest.update(block)
    return digest.hexdigest()


def sha256_tree(path: os.PathLike | str, names: tuple[str, ...] = ("dataset.yaml", "frames.csv")) -> str:
    """Checksum of a dataset's index files (its identity without hashing every image)."""
    path = Path(path)
    if path.is_file():
        return sha256_file(path)
    digest = hashlib.sha256()
    for name in names:
        p = path / name
        if p.exists():
            digest.update(name.encode())
            digest.update(sha256_file(p).encode())
    return digest.hexdigest()


def command_line() -> str:
    """The command line as the user typed it (program name shortened to ``famcli``)."""
    argv = list(sys.argv)
    if argv and Path(argv[0]).name in ("famcli", "__main__.py"):
        argv[0] = "famcli"
    return " ".join(argv)


def jsonable(value: Any, nan_as_none: bool = False) -> Any:
    """``value`` as plain JSON types: mappings (string keys), lists, numbers, strings, None.

    Paths become strings, tuples and sets lists, numpy scalars and arrays Python
    numbers and lists. With ``nan_as_none`` NaN and ±inf become None (JSON has
    no such numbers; ``json.dumps(..., allow_nan=False)`` then holds).
    """
    if isinstance(value, (str, bool)) or value is None:
        return value
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, Mapping):
        return {str(k): jsonable(v, nan_as_none) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [jsonable(v, nan_as_none) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), nan_as_none)
    if isinstance(value, np.generic):
        value = value.item()
    if nan_as_none and isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _installed_version(names: str) -> tuple[str, str | None]:
    from importlib import metadata

    for name in names.split("|"):
        try:
            return name, metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return names.split("|")[0], None


def dependency_versions() -> dict[str, Any]:
    """Versions of the dependencies that can change a number (:data:`NUMERIC_DEPENDENCIES`) and the BLAS.

    Returns
    -------
    dict
        ``{distribution name: version or None (not installed), ..., "blas": [...]}``; ``blas`` lists
        each BLAS library numpy has loaded as threadpoolctl sees it (``internal_api``, ``version``,
        ``num_threads``, ``architecture``): float sums in BLAS differ between builds and thread counts.
        Read from the installed packages' metadata, without importing them.
    """
    out: dict[str, Any] = dict(_installed_version(names) for names in NUMERIC_DEPENDENCIES)
    try:
        from threadpoolctl import threadpool_info

        out["blas"] = [{k: lib.get(k) for k in ("internal_api", "version", "num_threads", "architecture")}
                       for lib in threadpool_info() if lib.get("user_api") == "blas"]
    except Exception:  # noqa: BLE001 — provenance must never fail a run; an unreadable BLAS is recorded as such
        out["blas"] = None
    return out


def _threads() -> dict[str, Any]:
    from famcli.infra.threads import thread_report

    return thread_report()


def run_record(
    command: str | None = None,
    inputs: Mapping[str, Any] | None = None,
    parameters: Mapping[str, Any] | None = None,
    timings_s: Mapping[str, float] | None = None,
    **extra: Any,
) -> dict:
    """A provenance record; ``inputs`` maps a role to a path (checksummed) or any JSON value."""
    inputs_out = {}
    for role, value in (inputs or {}).items():
        if isinstance(value, (str, Path)) and Path(value).exists():
            inputs_out[role] = {"path": str(value), "sha256": sha256_tree(value)}
        else:
            inputs_out[role] = jsonable(value)
    record = {
        "famcli_version": famcli.__version__,
        "command": command if command is not None else command_line(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "dependencies": dependency_versions(),
        "threads": _threads(),
        "inputs": inputs_out,
        "parameters": jsonable(dict(parameters or {})),
        "timings_s": jsonable(dict(timings_s or {})),
    }
    record.update(jsonable(extra))
    return record


def write_run_json(folder: os.PathLike | str, **kwargs: Any) -> Path:
    """Write ``run.json`` into ``folder`` (see :func:`run_record` for the fields)."""
    path = Path(folder) / "run.json"
    path.write_text(json.dumps(run_record(**kwargs), indent=2) + "\n")
    return path
