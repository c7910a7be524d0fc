"""A dataset's frames through a familiarity model: select them, encode them, fit a memory, score them.

The one place that reads a dataset to encode it (docs/architecture.md §2): :mod:`famcli.features` and
:mod:`famcli.memory` work on arrays only, and :mod:`famcli.model` builds the models used here.
"""

from __future__ import annotations

import os
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from famcli.infra.errors import InputError, ParameterError
from famcli.features import crop as crops
from famcli.memory.base import Memory, check_compatible, describe_representation
from famcli.model import FamiliarityModel, vector_length

__all__ = ["encode_dataset", "encode_frames", "select_frames", "fit_dataset", "score_frames", "score_rotations", "SCORE_COLUMNS", "check_vectors_informative"]


def _positions(dataset, indices) -> np.ndarray:
    positions = np.arange(len(dataset)) if indices is None else np.asarray(indices, dtype=np.int64).ravel()
    if len(positions) == 0:
        raise InputError(f"no frames selected in {dataset.root}: nothing to encode")
    if positions.min() < 0 or positions.max() >= len(dataset):
        raise ParameterError("indices", f"frame positions must be in 0..{len(dataset) - 1} for {dataset.root}")
    return positions


def _check_vectors_memory(dataset, n_frames: int, models: Mapping[str, FamiliarityModel]) -> None:
    """Refuse before reading a frame when the vectors of ``n_frames`` frames cannot fit in memory."""
    from famcli.infra.limits import check_memory

    camera = getattr(dataset, "camera", None)  # no frame is read for this: a size-less raw without a camera is skipped
    total, parts = 0.0, []
    for name, model in models.items():
        frame = None
        if camera is not None:
            c0, c1 = model.crop_bounds(int(camera.width))
            frame = (c1 - c0, int(camera.height))
        d = vector_length(model.representation, frame)
        if d:
            total += 4.0 * n_frames * d  # float32
            parts.append(f"{model.representation.describe()}: {d:,}")
    if parts:
        check_memory(total, f"storing the vectors of {n_frames:,} frames ({'; '.join(parts)} values each)",
                     param="size", advice="choose a smaller size or fewer frames")


def encode_frames(dataset, frames: Sequence[int] | None, models: Mapping[str, FamiliarityModel],
                  chunk_size: int = 256, progress_desc: str | None = None) -> dict[str, np.ndarray]:
    """Read each selected frame once and encode it with every model: name → (n, d) float32.

    Frames are streamed in chunks (memory holds one chunk of images plus the
    results); representations that seed a per-image subsample number the frames
    by their position in ``frames``, so the vectors do not depend on ``chunk_size``.
    """
    from famcli.infra.progress import progress

    if chunk_size < 1:
        raise ParameterError("chunk_size", f"chunk_size must be at least 1, got {chunk_size}")
    positions = _positions(dataset, frames)
    _check_vectors_memory(dataset, len(positions), models)
    out: dict[str, np.ndarray | None] = {name: None for name in models}
    done = 0
    bar = progress(total=len(positions), desc=progress_desc, unit="frame") if progress_desc else None
    try:
        for _, images in dataset.iter_images(positions, chunk_size=chunk_size):
            for name, model in models.items():
                vecs = model.encode(images, first_index=done)
                if out[name] is None:
                    out[name] = np.empty((len(positions), vecs.shape[1]), dtype=np.float32)
                out[name][done : done + len(vecs)] = vecs
            done += len(images)
            if bar is not None:
                bar.update(len(images))
    finally:
        if bar is not None:
            bar.close()
    for name, vecs in out.items():
        if vecs is not None:
            check_vectors_informative(vecs, models[name].representation.name, f"frames of {dataset.root}")
    return out  # type: ignore[return-value]


def check_vectors_informative(vectors: np.ndarray, representation: str, what: str) -> None:
    """Refuse vectors that are all zeros; warn when every one is the same (every view then scores alike).

    Raises :class:`InputError` "every RAW vector of the N WHAT is empty (all zeros): …" — nothing to learn
    or analyse (every frame would match the first); the same vectors everywhere are a warning (a uniform
    world, one image repeated): familiarity cannot tell the views apart, so a basin of attraction of 100 %
    or a homing success says nothing.
    """
    if len(vectors) == 0:
        return
    if not vectors.any():
        raise InputError(f"every {representation} vector of the {len(vectors)} {what} is empty (all zeros): "
                         + ("the frames have no saturated colour" if representation == "hsv"
                            else "the frames carry nothing this representation sees"))
    if len(vectors) > 1 and not (vectors != vectors[0]).any():
        from famcli.infra.progress import warn_once

        message = (f"every {representation} vector of the {len(vectors)} {what} is the same: familiarity cannot tell "
                   "the views apart, so the results say nothing about the scene (a basin of attraction of 100 % "
                   "is no recognition)")
        warn_once(message, message)


def encode_dataset(dataset, model: FamiliarityModel, indices: Sequence[int] | None = None, chunk_size: int = 256,
                   progress_desc: str | None = None) -> np.ndarray:
    """Encode a dataset's frames (streamed in chunks, after the model's crop) into vectors (n, d) float32.

    Parameters
    ----------
    dataset : famcli.dataset.Dataset or path
    model : FamiliarityModel
    indices : sequence of int, optional
        Frame positions (rows of ``frames.csv``) in the order wanted; all by default.
    chunk_size : int
        Frames decoded at a time.
    progress_desc : str, optional
        Label of a progress bar on stderr (none when None).
    """
    from famcli.dataset import Dataset

    if isinstance(dataset, (str, os.PathLike)):
        dataset = Dataset.read(dataset)
    return encode_frames(dataset, indices, {"model": model}, chunk_size, progress_desc)["model"]


SCORE_COLUMNS = ["file", "sequence", "index", "place", "heading_deg", "familiarity"]


def select_frames(dataset, sequences=(), places=(), every: int = 1) -> np.ndarray:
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
        raise ParameterError("every", f"every must be at least 1, got {every}")
    positions = np.flatnonzero(mask)[::every]
    if len(positions) == 0:
        raise InputError(f"no frames selected in {dataset.root}: the selection is empty")
    return positions


def _num(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    if not np.isfinite(v):
        return None
    return int(v) if v.is_integer() else v


def fit_dataset(model: FamiliarityModel, dataset, indices: Sequence[int] | None = None, chunk_size: int = 256,
                progress_desc: str | None = None) -> FamiliarityModel:
    """Encode the selected frames and fit the model's memory on them, in table (route) order.

    ``model.memory.metadata`` then records the crop, the cropped frame size,
    the dataset and the stored frames (file, index) in order.
    """
    positions = _positions(dataset, indices)
    X = encode_dataset(dataset, model, indices=positions, chunk_size=chunk_size, progress_desc=progress_desc)
    model.memory.fit(X)
    f = dataset.frames.iloc[positions]
    first = crops.apply(dataset.read_image(int(positions[0]))[None], model.crop)
    model.memory.metadata = {
        "crop": None if model.crop is None else list(model.crop),
        "image_size": [int(first.shape[2]), int(first.shape[1])],
        "dataset": dataset.name,
        "stored_frames": {"file": f["file"].tolist(), "index": [_num(v) for v in f["index"]]},
        **({"model": model.spec.to_dict()} if model.spec is not None else {}),
    }
    return model


def _table(dataset, positions: np.ndarray) -> pd.DataFrame:
    f = dataset.frames.iloc[positions]
    return pd.DataFrame({c: f[c].to_numpy() for c in SCORE_COLUMNS[:-1]})


def _stored(memory: Memory, rows: np.ndarray) -> dict[str, list]:
    frames = (memory.metadata or {}).get("stored_frames") or {}
    files, idx = frames.get("file"), frames.get("index")
    if not files or len(files) != memory.n_stored:
        return {"nearest_file": [""] * len(rows), "nearest_index": [None] * len(rows)}
    return {"nearest_file": [files[r] for r in rows], "nearest_index": [idx[r] for r in rows]}


def score_frames(model: FamiliarityModel, dataset, indices: Sequence[int] | None = None, chunk_size: int = 256,
                 progress_desc: str | None = None, vectors: np.ndarray | None = None) -> pd.DataFrame:
    """Familiarity of the selected frames against a fitted model (one row each, in table order).

    Columns: ``file, sequence, index, place, heading_deg, familiarity``; a
    perfect memory adds ``nearest_stored`` (the row of the best stored vector,
    0-based, in training order), ``nearest_file`` and ``nearest_index`` (that
    stored frame's file and ``index`` in the training dataset).

    ``vectors``: the selected frames already encoded by :func:`encode_dataset`
    (not encoded again).
    """
    from famcli.memory.perfect import scores_by_stored_views

    memory = model.memory
    positions = _positions(dataset, indices)
    X = (encode_dataset(dataset, model, indices=positions, chunk_size=chunk_size, progress_desc=progress_desc)
         if vectors is None else np.asarray(vectors, dtype=np.float32))
    if len(X) != len(positions):
        raise ParameterError("vectors", f"vectors has {len(X)} rows for {len(positions)} selected frames")
    check_compatible(memory, None, X.shape[1])
    table = _table(dataset, positions)
    if scores_by_stored_views(memory):
        rows, score = memory.nearest(X)
        table["familiarity"] = score
        table["nearest_stored"] = rows
        for k, v in _stored(memory, rows).items():
            table[k] = v
    else:
        table["familiarity"] = memory.score_samples(X)
    return table


def score_rotations(model: FamiliarityModel, dataset, indices: Sequence[int] | None = None, metric: str = "ssd",
                    chunk_size: int = 256, progress_desc: str | None = None) -> pd.DataFrame:
    """Best column rotation of every selected frame (unwrapped panoramas), and for a perfect memory its best view.

    Needs a memory of ``raw`` vectors stored without a crop (full 360°
    panoramas). A perfect memory gives the columns of :func:`score_frames`
    (familiarity = minus the smallest difference over stored panoramas and
    rotations); another memory with ``score_rotations`` (Infomax, the mushroom
    body, a plugin's) gives the highest familiarity over the rotations
    (``metric`` does not apply). Both add ``best_shift_px``
    (the roll of the frame's columns that scores best) and
    ``best_heading_offset_deg`` (the frame's heading relative to the stored
    panorama, or to the heading the memory was trained facing,
    counter-clockwise positive, in [−180, 180); docs/architecture.md §3).
    """
    from famcli.memory.perfect import scores_by_stored_views
    from famcli.memory.rotation import RotationScanner, shift_to_heading_offset_deg
    from famcli.infra.progress import progress

    memory = model.memory
    by_stored = scores_by_stored_views(memory)  # the perfect memory's scan: the stored view, and any metric
    if not by_stored and not callable(getattr(memory, "score_rotations", None)):
        raise ParameterError("memory", f"rotation scans need a memory with score_rotations (perfect, Infomax, mb); "
                                       f"this one is {memory.kind}")
    params = memory.representation or {}
    if params.get("name") != "raw":
        raise ParameterError("representation", f"rotation scans compare raw pixels; the memory holds "
                                               f"{describe_representation(params)} vectors")
    if model.crop is not None:
        raise ParameterError("crop", f"rotation scans need whole panoramas; the memory was built with crop "
                                     f"{crops.describe(model.crop)}")
    meta = memory.metadata or {}
    size = params.get("size") or meta.get("image_size")
    if not size:
        raise InputError("the memory does not record its panorama size; rebuild it with famcli build-memory")
    w, h = (int(v) for v in size)
    if w * h != memory.n_features_in_:
        raise InputError(f"the memory's vectors ({memory.n_features_in_} values) are not {w}x{h} panoramas")
    positions = _positions(dataset, indices)
    X = encode_dataset(dataset, model, indices=positions, chunk_size=chunk_size)
    check_compatible(memory, None, X.shape[1])
    if not by_stored:
        F = np.empty((len(X), w))
        step = max(1, chunk_size)
        blocks = range(0, len(X), step)
        for a in (progress(blocks, desc=progress_desc or "", unit="block") if progress_desc else blocks):
            F[a : a + step] = memory.score_rotations(X[a : a + step], w)
        shifts = F.argmax(axis=1)  # first on ties, as argmin for the perfect memory
        table = _table(dataset, positions)
        table["familiarity"] = F[np.arange(len(X)), shifts]
        table["best_shift_px"] = shifts
        table["best_heading_offset_deg"] = shift_to_heading_offset_deg(shifts, w)
        return table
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
