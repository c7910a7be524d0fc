"""Encoding datasets in bounded memory, the thesis's crops, and rebuilding representations.

- :func:`encode_dataset` streams a dataset's frames in chunks through a
  representation: memory holds one chunk of images plus the (n, d) result.
- :func:`crop_images` keeps a horizontal band of columns, e.g. the centre third
  the thesis stores of each 90° view during route learning.
- :func:`representation_from_params` rebuilds a representation from the
  ``get_params()`` recorded with stored vectors (memories, analyses).
"""

from __future__ import annotations

import inspect
import math
import os
from typing import Any, Sequence

import numpy as np

from famcli.errors import InputError
from famcli.features.base import REGISTRY, Representation, as_batch

__all__ = ["encode_dataset", "crop_images", "crop_bounds", "parse_crop", "representation_from_params"]

_CENTRE_THIRD = ("centre-third", "center-third")


def parse_crop(crop) -> tuple[float, float] | None:
    """A crop as fractions (x0, x1) of the image width, 0 ≤ x0 < x1 ≤ 1, or None for no crop.

    Accepts None, ``"centre-third"`` (= (1/3, 2/3)), ``"none"``/``"full"``, a
    string ``"X0,X1"`` or a pair of numbers.
    """
    if crop is None:
        return None
    if isinstance(crop, str):
        text = crop.strip().lower()
        if text in ("", "none", "full"):
            return None
        if text in _CENTRE_THIRD:
            return (1.0 / 3.0, 2.0 / 3.0)
        try:
            x0, x1 = (float(v) for v in text.split(","))
        except ValueError:
            raise InputError(f"crop {crop!r} is not 'centre-third' or fractions X0,X1 of the width (e.g. 0.25,0.75)") from None
    else:
        try:
            x0, x1 = (float(v) for v in crop)
        except (TypeError, ValueError):
            raise InputError(f"crop {crop!r} is not 'centre-third' or fractions (x0, x1) of the width") from None
    if not (0.0 <= x0 < x1 <= 1.0):
        raise InputError(f"crop fractions must satisfy 0 <= x0 < x1 <= 1, got {x0:g},{x1:g}")
    return (x0, x1)


def crop_bounds(width_px: int, crop) -> tuple[int, int]:
    """Column range [c0, c1) a crop keeps of an image ``width_px`` wide.

    c0 = ⌊x0·w + ½⌋, c1 = ⌊x1·w + ½⌋ (nearest column edge), so ``centre-third``
    of a 64-wide view is columns 21..42 (22 columns, 21 on either side).
    """
    fr = parse_crop(crop)
    if fr is None:
        return 0, int(width_px)
    c0 = int(math.floor(fr[0] * width_px + 0.5))
    c1 = int(math.floor(fr[1] * width_px + 0.5))
    if c1 <= c0:
        raise InputError(f"crop {crop!r} of an image {width_px} pixels wide keeps no column")
    return c0, c1


def crop_images(images, crop) -> np.ndarray:
    """Keep columns [c0, c1) of every image in a batch (n, h, w[, 3]) (a view, no copy).

    ``crop`` is None (everything), ``"centre-third"`` (the centre third of the
    width, as the thesis stores of each 90° view) or fractions (x0, x1).
    """
    arr = as_batch(images)
    if crop is None:
        return arr
    c0, c1 = crop_bounds(arr.shape[2], crop)
    return arr[:, :, c0:c1]


def _accepts_first_index(rep: Representation) -> bool:
    try:
        return "first_index" in inspect.signature(rep.encode).parameters
    except (TypeError, ValueError):
        return False


def encode_dataset(
    dataset,
    representation: Representation,
    indices: Sequence[int] | None = None,
    chunk_size: int = 256,
    crop=None,
    progress_desc: str | None = None,
) -> np.ndarray:
    """Encode a dataset's frames (streamed in chunks) into vectors (n, d) float32.

    Parameters
    ----------
    dataset : famcli.dataset.Dataset or path
        The dataset (a path is opened with ``Dataset.read``).
    representation : Representation
        What to encode with.
    indices : sequence of int, optional
        Frame positions (rows of ``frames.csv``), in the order wanted; all
        frames by default. An empty selection raises :class:`InputError`.
    chunk_size : int
        Frames decoded at a time; memory holds one chunk of images.
    crop : None, "centre-third" or (x0, x1)
        Columns kept of each frame before encoding (see :func:`crop_images`).
    progress_desc : str, optional
        Label of the progress bar on stderr (none when None).

    Representations whose subsampling is seeded per image (textons) number the
    frames by their position in ``indices``, so the vectors do not depend on
    ``chunk_size``.
    """
    from famcli.dataset import Dataset
    from famcli.progress import progress

    if isinstance(dataset, (str, os.PathLike)):
        dataset = Dataset.read(dataset)
    positions = np.arange(len(dataset)) if indices is None else np.asarray(indices, dtype=np.int64).ravel()
    if len(positions) == 0:
        raise InputError(f"no frames selected in {dataset.root}: nothing to encode")
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be at least 1, got {chunk_size}")
    if positions.min() < 0 or positions.max() >= len(dataset):
        raise InputError(f"frame positions must be in 0..{len(dataset) - 1} for {dataset.root}")
    parse_crop(crop)  # fail before decoding anything
    with_index = _accepts_first_index(representation)
    out: np.ndarray | None = None
    done = 0
    bar = progress(total=len(positions), desc=progress_desc or "", unit="frame") if progress_desc else None
    try:
        for _, images in dataset.iter_images(positions, chunk_size=chunk_size):
            batch = crop_images(images, crop)
            vecs = representation.encode(batch, first_index=done) if with_index else representation.encode(batch)
            vecs = np.asarray(vecs, dtype=np.float32)
            if out is None:
                out = np.empty((len(positions), vecs.shape[1]), dtype=np.float32)
            out[done : done + len(vecs)] = vecs
            done += len(vecs)
            if bar is not None:
                bar.update(len(vecs))
    finally:
        if bar is not None:
            bar.close()
    assert out is not None
    return out


def representation_from_params(params: dict[str, Any], dictionary=None) -> Representation:
    """Rebuild a representation from its recorded ``get_params()``.

    Parameters
    ----------
    params : dict
        As returned by ``Representation.get_params()`` (``name`` included).
    dictionary : TextonDictionary or path, optional
        Needed for ``textons``; its checksum must equal the recorded one.

    Raises :class:`InputError` for an unknown name, a missing dictionary (the
    message names ``--textons``) or a dictionary other than the recorded one.
    """
    from famcli import features  # noqa: F401  (registers the built-ins)

    if not isinstance(params, dict) or "name" not in params:
        raise InputError(f"recorded representation parameters lack a name: {params!r}")
    name = params["name"]
    if name not in REGISTRY:
        raise InputError(f"unknown representation {name!r} (known: {', '.join(sorted(REGISTRY))})")
    cls = REGISTRY[name]
    if hasattr(cls, "from_params"):
        return cls.from_params(params, dictionary=dictionary)
    return cls(**{k: v for k, v in params.items() if k != "name"})
