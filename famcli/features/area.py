"""Every window of a homing step resized at once, byte for byte as ``cv2.resize(crop, size, INTER_AREA)``.

Where a window is shrunk by a factor that is not whole, OpenCV weighs each source pixel by its overlap
with the output cell (its ``resizeArea_`` for uint8, in float32): for every source row, each output column
sums its cells' ``pixel · alpha`` in the table's order; each output row then sums ``beta · row`` over its
source rows, in order, and rounds half to even. The tables depend only on the window's size, so every
window of a step has the same ones and differs only by where it starts. :func:`area_resize_windows` runs
each of OpenCV's additions once across all the windows, in the same order, with the same float32
roundings: every window's pixels are the one-window resize's. The exported C runs the same batch
(``area.c``'s ``prepare_windows``), so C and Python stay one algorithm. Written by hand because no
library resizes many overlapping crops of one image in one call.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["area_table", "area_resize_windows"]


@functools.lru_cache(maxsize=64)
def area_table(size_in: int, size_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """OpenCV's table of source cells per output cell (``computeResizeAreaTab``) for ``size_in`` → ``size_out``.

    Returns
    -------
    out_index, in_index : ndarray of int64
        Entry k adds input pixel ``in_index[k]`` to output pixel ``out_index[k]`` ...
    weight : ndarray of float32
        ... with this weight; entries run in OpenCV's order (output pixel by output pixel, left to right).
        Read-only: the tables are kept for the next frame of the same sizes.
    """
    scale = 1.0 / (size_out / size_in)  # as OpenCV computes it: the inverse of the output-to-input ratio
    rows: list[tuple[int, int, float]] = []
    for d in range(size_out):
        f1 = d * scale
        f2 = f1 + scale
        cell = min(scale, size_in - f1)
        s1, s2 = math.ceil(f1), min(math.floor(f2), size_in - 1)
        s1 = min(s1, s2)
        if s1 - f1 > 1e-3:
            rows.append((d, s1 - 1, (s1 - f1) / cell))
        rows += [(d, s, 1.0 / cell) for s in range(s1, s2)]
        if f2 - s2 > 1e-3:
            rows.append((d, s2, min(min(f2 - s2, 1.0), cell) / cell))
    out_index, in_index, weight = (np.array(v) for v in zip(*rows))
    tables = out_index.astype(np.int64), in_index.astype(np.int64), weight.astype(np.float32)
    for t in tables:
        t.flags.writeable = False
    return tables


@functools.lru_cache(maxsize=64)
def _rows_by_term(size_in: int, size_out: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`area_table` of the rows as (terms, size_out) input index and weight (:func:`_terms_by_output`)."""
    return _terms_by_output(*area_table(size_in, size_out), size_out)


def _terms_by_output(out_index: np.ndarray, in_index: np.ndarray, weight: np.ndarray, size_out: int):
    """The table as (terms, size_out) arrays of input index and weight, term t of each output in table order;
    outputs with fewer terms are padded with weight 0 (adding 0 · x = +0 to a sum of non-negative values
    leaves it as it is)."""
    counts = np.bincount(out_index, minlength=size_out)
    first = np.r_[0, np.cumsum(counts)[:-1]]
    term = np.arange(len(out_index)) - first[out_index]
    index = np.zeros((counts.max(), size_out), dtype=np.int64)
    w = np.zeros((counts.max(), size_out), dtype=np.float32)
    index[term, out_index] = in_index
    w[term, out_index] = weight
    return index, w


def area_resize_windows(gray: np.ndarray, starts: np.ndarray, width_px: int,
                        size: tuple[int, int]) -> np.ndarray | None:
    """``cv2.resize(gray[:, x0:x0 + width_px], size, interpolation=cv2.INTER_AREA)`` for every x0 in ``starts``.

    Parameters
    ----------
    gray : ndarray of uint8, shape (height, width)
        The greyscale frame.
    starts : ndarray of int
        Each window's first column; every window lies inside the frame.
    width_px : int
        The windows' width in pixels.
    size : (int, int)
        Output (width, height) in pixels.

    Returns
    -------
    ndarray of uint8, shape (len(starts), height_out, width_out), or None
        Byte for byte OpenCV's one-window resizes. None where OpenCV takes another path than the weighted
        overlap (a copy, whole factors in both directions, an enlargement): callers then resize each crop.
    """
    w_out, h_out = size
    height = gray.shape[0]
    if not (0 < w_out <= width_px and 0 < h_out <= height) or len(starts) == 0:
        return None
    scale_x, scale_y = 1.0 / (w_out / width_px), 1.0 / (h_out / height)  # OpenCV's, in double
    if abs(scale_x - round(scale_x)) < np.finfo(float).eps and abs(scale_y - round(scale_y)) < np.finfo(float).eps:
        return None  # whole factors both ways: OpenCV sums blocks instead
    frame = gray.astype(np.float32)
    starts = np.asarray(starts, dtype=np.int64)
    step = np.diff(starts)
    even = len(starts) > 1 and step[0] > 0 and (step == step[0]).all()
    # The horizontal pass for every source row and window at once: rows[c] is output column c, (height, windows).
    rows = np.zeros((w_out, height, len(starts)), dtype=np.float32)
    term = np.empty((height, len(starts)), dtype=np.float32)
    for c, s, a in zip(*area_table(width_px, w_out)):
        src = frame[:, starts[0] + s: starts[-1] + s + 1: step[0]] if even else frame[:, starts + s]
        rows[c] += np.multiply(src, a, out=term)
    # The vertical pass: each output row adds beta · row over its source rows, in the table's order.
    index, beta = _rows_by_term(height, h_out)
    total = np.zeros((w_out, h_out, len(starts)), dtype=np.float32)
    taken = np.empty_like(total)
    for t in range(len(index)):
        np.take(rows, index[t], axis=1, out=taken)
        total += np.multiply(taken, beta[t][None, :, None], out=taken)
    out = np.rint(total, out=total)  # half to even, as OpenCV's saturate_cast
    return np.clip(out, 0, 255).astype(np.uint8).transpose(2, 1, 0)
