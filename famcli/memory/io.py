"""Memories on disk: ``.npz`` with a JSON header, loaded with ``allow_pickle=False``.

Layout of a memory file::

    header        uint8 array: UTF-8 JSON {"format": "famcli-memory", "format_version": 1,
                  "kind", "params", "representation", "metadata", "n_features",
                  "famcli_version"}
    <arrays>      per kind: perfect → vectors (n, d) float32;
                  infomax → weights (M, N) float64, standardization [offset, scale],
                  n_samples_seen

``representation`` holds the parameters of the representation that encoded the
vectors (its ``get_params()``, e.g. a texton dictionary's sha256); ``metadata``
holds how frames were turned into vectors beyond that (crop, source dataset).
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

import famcli
from famcli.atomic import atomic_file
from famcli.errors import InputError
from famcli.memory.base import Memory

__all__ = ["save_memory", "load_memory", "check_compatible", "memory_kinds", "make_memory", "describe_representation"]

FORMAT = "famcli-memory"
FORMAT_VERSION = 1


def _kinds() -> dict[str, type[Memory]]:
    from famcli.memory.infomax import Infomax
    from famcli.memory.perfect import PerfectMemory

    return {PerfectMemory.kind: PerfectMemory, Infomax.kind: Infomax}


def memory_kinds() -> list[str]:
    """Names of the memory kinds (``perfect``, ``infomax``)."""
    return sorted(_kinds())


def make_memory(kind: str, **params: Any) -> Memory:
    """Build a memory by kind; unknown kinds list the known ones."""
    kinds = _kinds()
    if kind not in kinds:
        raise InputError(f"unknown memory kind {kind!r} (known: {', '.join(sorted(kinds))})")
    return kinds[kind](**params)


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, Path):
        return str(v)
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def save_memory(memory: Memory, path: os.PathLike | str, overwrite: bool = False) -> Path:
    """Write a fitted memory to ``path`` (.npz), atomically.

    Raises
    ------
    OutputExistsError
        ``path`` exists and not ``overwrite``.
    """
    path = Path(path)
    try:
        arrays = memory._arrays()
    except AttributeError:
        raise InputError(f"cannot save an unfitted {memory.kind} memory") from None
    header = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "kind": memory.kind,
        "params": _jsonable(memory.get_params()),
        "representation": _jsonable(memory.representation),
        "metadata": _jsonable(getattr(memory, "metadata", {}) or {}),
        "n_features": int(memory.n_features_in_),
        "famcli_version": famcli.__version__,
    }
    blob = np.frombuffer(json.dumps(header, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    with atomic_file(path, overwrite=overwrite) as tmp:
        with open(tmp, "wb") as fh:  # a file object: np.savez must not append another ".npz"
            np.savez(fh, header=blob, **arrays)
    return path


def load_memory(path: os.PathLike | str) -> Memory:
    """Read a memory written by :func:`save_memory`.

    Raises
    ------
    InputError
        The file is missing, not an .npz, not a famcli memory, or damaged.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"memory file not found: {path}")
    if not zipfile.is_zipfile(path):
        raise InputError(f"{path} is not a readable famcli memory: not an .npz (zip) file")
    try:
        with np.load(path, allow_pickle=False) as z:
            files = set(z.files)
            if "header" not in files:
                raise InputError(f"{path} is not a famcli memory (an .npz without a famcli header; it holds: "
                                 f"{', '.join(sorted(files)) or 'nothing'})")
            header = json.loads(bytes(z["header"]).decode("utf-8"))
            if not isinstance(header, dict) or header.get("format") != FORMAT:
                what = header.get("format") if isinstance(header, dict) else None
                raise InputError(f"{path} is not a famcli memory (its header says format {what!r})")
            arrays = {k: z[k] for k in files if k != "header"}
    except InputError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError, UnicodeDecodeError) as exc:
        raise InputError(f"{path} is not a readable famcli memory (.npz): {exc}") from None
    if header.get("format_version", 0) > FORMAT_VERSION:
        raise InputError(f"{path} was written by a newer famcli (memory format {header['format_version']}); upgrade famcli")
    kinds = _kinds()
    kind = header.get("kind")
    if kind not in kinds:
        raise InputError(f"{path}: unknown memory kind {kind!r} (known: {', '.join(sorted(kinds))})")
    try:
        mem = kinds[kind]._from_arrays(header.get("params", {}), arrays, header.get("representation"))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path} is a damaged {kind} memory: {exc}") from None
    if mem.n_features_in_ != header.get("n_features"):
        raise InputError(f"{path} is a damaged {kind} memory: {mem.n_features_in_} features stored, "
                         f"header says {header.get('n_features')}")
    mem.metadata = header.get("metadata", {}) or {}
    return mem


def describe_representation(params: dict | None) -> str:
    """A short label of representation parameters, e.g. ``raw(size=[16, 12])``."""
    if not params:
        return "an unrecorded representation"
    rest = ", ".join(f"{k}={v}" for k, v in sorted(params.items()) if k != "name")
    return f"{params.get('name', '?')}({rest})"


def check_compatible(memory: Memory, representation_params: dict | None, n_features: int | None = None) -> None:
    """Refuse to score vectors encoded differently from the memory's.

    Parameters
    ----------
    memory : Memory
    representation_params : dict
        ``get_params()`` of the representation the views were encoded with.
    n_features : int, optional
        Length of the vectors to be scored.

    Raises
    ------
    InputError
        Naming both representations (or both lengths).
    """
    mine = _jsonable(memory.representation) if memory.representation else None
    theirs = _jsonable(representation_params) if representation_params else None
    if mine is not None and theirs is not None and mine != theirs:
        raise InputError(
            f"the memory was built from {describe_representation(mine)} vectors, but the views are encoded as "
            f"{describe_representation(theirs)}; encode them the same way"
        )
    if n_features is not None and hasattr(memory, "n_features_in_") and n_features != memory.n_features_in_:
        raise InputError(
            f"the memory holds vectors of length {memory.n_features_in_} "
            f"({describe_representation(mine)}), the views have length {n_features}"
        )
