"""Encoded frames kept on disk, keyed by the dataset's content and the encoding's parameters.

A route evaluation of two survey traversals reads and encodes 70,000 frames before it scores one
pair. A second run that changes only what comes after the encoding (the memory, the tolerance, the
sequence search) needs the same vectors: :func:`encode_cached` finds them in ``cache_dir/vectors``
instead of encoding again.

The key is a SHA-256 of
- the dataset's content: its ``dataset.yaml`` and ``frames.csv`` and the bytes of every frame file, in
  the order of ``frames.csv`` (a frame edited in place, even at the same size and time, is another
  dataset; a copy of the dataset elsewhere is the same one);
- what the encoding depends on: famcli's version, the representation's parameters and every array it
  holds (a texton dictionary's centres), and the crop.

Each entry is one float32 ``.npy`` (frames × values), written whole or not at all (an atomic rename).
An entry that cannot be read back as such is encoded again; a cache that cannot be written is a
warning, not an error: the run goes on without it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

__all__ = ["dataset_digest", "encoding_digest", "encode_cached"]


def dataset_digest(dataset) -> str:
    """SHA-256 of a dataset's ``dataset.yaml``, ``frames.csv`` and frame files' bytes (in frames order)."""
    digest = hashlib.sha256()
    for name in ("dataset.yaml", "frames.csv"):
        path = Path(dataset.root) / name
        if path.is_file():
            digest.update(name.encode() + b"\0" + path.read_bytes())
    for i in range(len(dataset)):
        with open(dataset.frame_file(i), "rb") as fh:  # the dataset's own path policy: no link out of the folder
            data = fh.read()
        digest.update(len(data).to_bytes(8, "little") + data)
    return digest.hexdigest()


def _arrays(obj: Any, depth: int = 2):
    """The numpy arrays an object holds, in attribute order, a level of sub-objects deep (sorted names)."""
    for name, value in sorted(getattr(obj, "__dict__", {}).items()):
        if isinstance(value, np.ndarray):
            yield name, value
        elif depth > 1 and hasattr(value, "__dict__") and not isinstance(value, type):
            for sub, array in _arrays(value, depth - 1):
                yield f"{name}.{sub}", array


def encoding_digest(model) -> str:
    """SHA-256 of what a model's ``encode`` depends on: famcli's version, representation, its arrays, crop."""
    import famcli

    params = model.get_params()
    text = json.dumps({"famcli": famcli.__version__, "representation": params["representation"],
                       "kind": type(model.representation).__name__, "crop": params["crop"]},
                      sort_keys=True, default=str)
    digest = hashlib.sha256(text.encode())
    for name, array in _arrays(model.representation):
        digest.update(name.encode() + str(array.dtype).encode() + str(array.shape).encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def _load(path: Path, n_frames: int) -> np.ndarray | None:
    try:
        vectors = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError):
        return None
    if vectors.dtype != np.float32 or vectors.ndim != 2 or len(vectors) != n_frames:
        return None
    return vectors


def _store(path: Path, vectors: np.ndarray) -> None:
    from famcli.infra.atomic import atomic_file
    from famcli.infra.errors import FamcliError
    from famcli.infra.progress import warn

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_file(path, overwrite=True) as tmp:
            np.save(tmp, np.ascontiguousarray(vectors, dtype=np.float32))
    except (OSError, FamcliError) as exc:
        warn(f"could not keep the encoded frames in the cache ({exc}); going on without it")


def encode_cached(dataset, models: Mapping[str, Any], cache_dir, chunk_size: int = 256,
                  progress_desc: str | None = None) -> tuple[dict[str, np.ndarray], list[str]]:
    """:func:`famcli.frames.encode_frames` of every frame, through the cache in ``cache_dir/vectors``.

    Returns
    -------
    vectors : dict name → ndarray (n_frames, d) float32
        Read-only memory maps for the entries found.
    cached : list of str
        The models whose vectors came from the cache.
    """
    from famcli.frames import encode_frames

    folder = Path(cache_dir) / "vectors"
    digest = dataset_digest(dataset)
    out: dict[str, np.ndarray] = {}
    paths: dict[str, Path] = {}
    for name, model in models.items():
        key = hashlib.sha256(f"{digest}:{encoding_digest(model)}".encode()).hexdigest()
        paths[name] = folder / f"{key}.npy"
        found = _load(paths[name], len(dataset)) if paths[name].is_file() else None
        if found is not None:
            out[name] = found
    cached = list(out)
    missing = {name: model for name, model in models.items() if name not in out}
    if missing:
        encoded = encode_frames(dataset, None, missing, chunk_size, progress_desc)
        for name, vectors in encoded.items():
            _store(paths[name], vectors)
            out[name] = vectors
    return {name: out[name] for name in models}, cached
