"""Datasets in, memories and score tables out: the library behind ``build-memory`` and ``score``.

- :func:`select_frames`: frame positions by sequence, place and every Nth.
- :func:`build_memory`: encode a selection (streamed) and fit a memory, recording
  the representation, crop and stored frames.
- :func:`score_frames`: familiarity of a selection against a memory (with the
  best-matching stored frame for a perfect memory).
- :func:`score_rotations`: the panoramic rotation scan of every selected frame
  against the stored panoramas of a raw-pixel perfect memory.
"""

from __future__ import annotations

from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd

from famcli.errors import InputError
from famcli.memory.base import Memory
from famcli.memory.io import check_compatible, describe_representation, make_memory
from famcli.memory.perfect import PerfectMemory
from famcli.memory.rotation import RotationScanner, shift_to_heading_offset_deg

__all__ = ["select_frames", "build_memory", "score_frames", "score_rotations", "SCORE_COLUMNS"]

SCORE_COLUMNS = ["file", "sequence", "index", "place", "heading_deg", "familiarity"]


def select_frames(dataset, sequences: Iterable[str] = (), places: Iterable[str] = (), every: int = 1) -> np.ndarray:
    """Positions (rows of frames.csv) of the frames in ``sequences`` and ``places``, every Nth of them.

    Empty ``sequences`` / ``places`` mean no restriction. Every-Nth applies to
    the selected frames in table order (the first one kept).

    Raises
    ------
    InputError
        A named sequence or place does not exist (the message lists those that
        do), or nothing is selected.
    """
    f = dataset.frames
    mask = np.ones(len(f), dtype=bool)
    for column, wanted, known in (("sequence", list(sequences), dataset.sequences()),
                                  ("place", list(places), dataset.places())):
        if not wanted:
            continue
        missing = [w for w in wanted if w not in set(known)]
        if missing:
            listed = ", ".join(known[:20]) + (" …" if len(known) > 20 else "") if known else "none"
            raise InputError(f"{dataset.root} has no {column} {', '.join(repr(m) for m in missing)} "
                             f"({column}s: {listed})")
        mask &= f[column].isin(wanted).to_numpy()
    if every < 1:
        raise InputError(f"--every must be at least 1, got {every}")
    positions = np.flatnonzero(mask)[::every]
    if len(positions) == 0:
        raise InputError(f"no frames selected in {dataset.root}: the selection is empty")
    return positions


def _frame_size(dataset, position: int, crop) -> list[int]:
    from famcli.features.encode import crop_images

    img = crop_images(dataset.read_image(int(position))[None], crop)
    return [int(img.shape[2]), int(img.shape[1])]


def build_memory(
    dataset,
    representation,
    kind: str = "perfect",
    indices: Sequence[int] | None = None,
    crop=None,
    memory_params: dict[str, Any] | None = None,
    chunk_size: int = 256,
    progress_desc: str | None = None,
) -> Memory:
    """Encode the selected frames and fit a memory on them, in table (route) order.

    Parameters
    ----------
    dataset : famcli.dataset.Dataset
    representation : famcli.features.base.Representation
    kind : {"perfect", "infomax"}
    indices : positions of the frames to store (all by default)
    crop : None, "centre-third" or (x0, x1) fractions of the width
    memory_params : constructor parameters of the memory (e.g. Infomax's n_novelty)

    Returns
    -------
    Memory
        Fitted; ``memory.representation`` holds ``representation.get_params()``
        and ``memory.metadata`` the crop, the encoded image size and the stored
        frames (file, index) in order.
    """
    from famcli.features.encode import encode_dataset, parse_crop

    positions = np.arange(len(dataset)) if indices is None else np.asarray(indices, dtype=np.int64)
    if len(positions) == 0:
        raise InputError(f"no frames selected in {dataset.root}: the selection is empty")
    fr = parse_crop(crop)
    memory = make_memory(kind, representation=representation.get_params(), **(memory_params or {}))
    X = encode_dataset(dataset, representation, indices=positions, chunk_size=chunk_size, crop=fr,
                       progress_desc=progress_desc)
    memory.fit(X)
    f = dataset.frames.iloc[positions]
    memory.metadata = {
        "crop": None if fr is None else list(fr),
        "image_size": _frame_size(dataset, positions[0], fr),
        "dataset": dataset.name,
        "stored_frames": {"file": f["file"].tolist(), "index": [_num(v) for v in f["index"]]},
    }
    return memory


def _num(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    if not np.isfinite(v):
        return None
    return int(v) if v.is_integer() else v


def _table(dataset, positions: np.ndarray) -> pd.DataFrame:
    f = dataset.frames.iloc[positions]
    return pd.DataFrame({c: f[c].to_numpy() for c in SCORE_COLUMNS[:-1]})


def _stored(memory: Memory, rows: np.ndarray) -> dict[str, list]:
    frames = (memory.metadata or {}).get("stored_frames") or {}
    files, idx = frames.get("file"), frames.get("index")
    if not files or len(files) != getattr(memory, "n_stored", -1):
        return {"nearest_file": [""] * len(rows), "nearest_index": [None] * len(rows)}
    return {"nearest_file": [files[r] for r in rows], "nearest_index": [idx[r] for r in rows]}


def score_frames(memory: Memory, dataset, representation, indices: Sequence[int] | None = None,
                 chunk_size: int = 256, progress_desc: str | None = None) -> pd.DataFrame:
    """Familiarity of the selected frames (one row each, in table order).

    The frames get the memory's crop. Columns: ``file, sequence, index, place,
    heading_deg, familiarity``; a perfect memory adds ``nearest_stored`` (the
    row of the best stored vector, 0-based, in training order),
    ``nearest_file`` and ``nearest_index`` (that stored frame's file and
    ``index`` in the training dataset).
    """
    from famcli.features.encode import encode_dataset

    check_compatible(memory, representation.get_params())
    positions = np.arange(len(dataset)) if indices is None else np.asarray(indices, dtype=np.int64)
    crop = (memory.metadata or {}).get("crop")
    X = encode_dataset(dataset, representation, indices=positions, chunk_size=chunk_size, crop=crop,
                       progress_desc=progress_desc)
    check_compatible(memory, None, X.shape[1])
    table = _table(dataset, positions)
    if isinstance(memory, PerfectMemory):
        rows, score = memory.nearest(X)
        table["familiarity"] = score
        table["nearest_stored"] = rows
        for k, v in _stored(memory, rows).items():
            table[k] = v
    else:
        table["familiarity"] = memory.score_samples(X)
    return table


def score_rotations(memory: Memory, dataset, representation, indices: Sequence[int] | None = None,
                    metric: str = "ssd", chunk_size: int = 256, progress_desc: str | None = None) -> pd.DataFrame:
    """Best stored panorama and column rotation of every selected frame (unwrapped panoramas).

    Needs a perfect memory of ``raw`` vectors stored without a crop (full
    360° panoramas). Columns as :func:`score_frames` (familiarity = minus the
    smallest difference over stored panoramas and rotations) plus
    ``best_shift_px`` (the roll of the frame's columns that matches best) and
    ``best_heading_offset_deg`` (the frame's heading relative to that stored
    panorama, counter-clockwise positive, in [−180, 180); DESIGN §3).
    """
    from famcli.features.encode import encode_dataset
    from famcli.progress import progress

    if not isinstance(memory, PerfectMemory):
        raise InputError(f"rotation scans need a perfect memory (this one is {memory.kind}); build it with --kind perfect")
    params = memory.representation or {}
    if params.get("name") != "raw":
        raise InputError(f"rotation scans compare raw pixels; the memory holds {describe_representation(params)} vectors "
                         "(build it with --representation raw)")
    meta = memory.metadata or {}
    if meta.get("crop") is not None:
        raise InputError("rotation scans need whole panoramas; the memory was built with --crop "
                         f"{','.join(f'{v:g}' for v in meta['crop'])}")
    check_compatible(memory, representation.get_params())
    size = params.get("size") or meta.get("image_size")
    if not size:
        raise InputError("the memory does not record its panorama size; rebuild it with famcli build-memory")
    w, h = (int(v) for v in size)
    if w * h != memory.n_features_in_:
        raise InputError(f"the memory's vectors ({memory.n_features_in_} values) are not {w}x{h} panoramas")
    positions = np.arange(len(dataset)) if indices is None else np.asarray(indices, dtype=np.int64)
    X = encode_dataset(dataset, representation, indices=positions, chunk_size=chunk_size)
    check_compatible(memory, None, X.shape[1])
    scanner = RotationScanner(memory.vectors_.reshape(-1, h, w))
    rows = np.empty(len(X), dtype=np.int64)
    shifts = np.empty(len(X), dtype=np.int64)
    diffs = np.empty(len(X))
    for a, x in enumerate(progress(X, desc=progress_desc or "", unit="frame") if progress_desc else X):
        D = scanner.scan(x.reshape(h, w), metric)
        i, k = np.unravel_index(int(np.argmin(D)), D.shape)
        rows[a], shifts[a], diffs[a] = i, k, D[i, k]
    if metric == "ssd":
        # Exact float64 SSD at the winning rotation (the float32 spectra only rank).
        for a, x in enumerate(X):
            d = np.roll(x.reshape(h, w).astype(np.float64), shifts[a], axis=1) - memory.vectors_[rows[a]].reshape(h, w)
            diffs[a] = float(np.einsum("ij,ij->", d, d))
    table = _table(dataset, positions)
    table["familiarity"] = 0.0 - diffs
    table["nearest_stored"] = rows
    for k, v in _stored(memory, rows).items():
        table[k] = v
    table["best_shift_px"] = shifts
    table["best_heading_offset_deg"] = shift_to_heading_offset_deg(shifts, w)
    return table
