"""SeqSLAM on blocks of score rows: the contrast normalisation by OpenCV's box filters, the line search in float32.

The same mathematics as :mod:`famcli.analysis.sequences` (whose functions are the reference, in
float64 on a whole matrix), laid out for blocks of query rows:

- :func:`contrast_normalise32`: each row's window sums and sums of squares by ``cv2.boxFilter`` and
  ``cv2.sqrBoxFilter`` (running sums in double precision, zeros beyond the row's ends) instead of
  cumulative sums gathered by index; values centred on their row's mean, as the reference does;
- :func:`line_search32`: every speed's line sums added in float32 over a few rows at a time, so that
  the sums stay in the processor's cache; the ``L − inside`` correction of the reference is not
  needed, because a point outside the matrix counts as 0.

Each row is computed alone, so a block's rows are the same bytes whatever block they are in.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

__all__ = ["contrast_normalise32", "line_search32"]

#: Bytes of line sums worked on at once: a few rows of a long reference, within a core's L2 cache.
_LINE_TILE_BYTES = 1 << 19


def contrast_normalise32(scores: np.ndarray, radius: int) -> np.ndarray:
    """SeqSLAM's local contrast enhancement of minus ``scores``, row by row, as float32.

    ``D = −scores``; each ``D[q, r]`` becomes ``(D[q, r] − μ) / σ`` with μ and σ the mean and sample
    s.d. of ``D[q, r − radius … r + radius]`` clipped at the row's ends (a flat window gives 0), as
    :func:`famcli.analysis.sequences.local_contrast_normalise`.

    Parameters
    ----------
    scores : ndarray (n_rows, n_reference)
        Familiarities (higher = more familiar), finite.
    radius : int
        Half-width of the window, reference frames (≥ 1).

    Returns
    -------
    ndarray (n_rows, n_reference) float32
    """
    import cv2

    D = 0.0 - np.asarray(scores, dtype=np.float64)
    n = D.shape[1]
    D -= D.mean(axis=1, keepdims=True)  # centred: the window's variance is accurate for any level
    width = 2 * int(radius) + 1
    s1 = cv2.boxFilter(D, cv2.CV_64F, (width, 1), normalize=False, borderType=cv2.BORDER_CONSTANT)
    s2 = cv2.sqrBoxFilter(D, cv2.CV_64F, (width, 1), normalize=False, borderType=cv2.BORDER_CONSTANT)
    r = np.arange(n)
    count = (np.minimum(n, r + radius + 1) - np.maximum(0, r - radius)).astype(np.float64)
    s1 /= count  # now the window's mean
    s2 -= s1 * s1 * count
    with np.errstate(invalid="ignore", divide="ignore"):
        s2 *= np.where(count > 1, 1.0 / (count - 1), 0.0)
    np.maximum(s2, 0.0, out=s2)
    np.sqrt(s2, out=s2)  # now σ
    # The row's largest |D| before centring sets the flat test, as in the reference.
    level = np.abs(0.0 - np.asarray(scores, dtype=np.float64)).max(axis=1, keepdims=True) + 1e-300
    flat = s2 <= 1e-9 * level
    D -= s1
    s2[flat] = 1.0
    D /= s2
    D[flat] = 0.0
    return D.astype(np.float32)


def _search_rows(X: np.ndarray, off: int, r0: int, r1: int, shifts, best: np.ndarray, which: np.ndarray,
                 step: int) -> None:
    """New rows ``r0 … r1 − 1``: every speed's line sums, a tile of ``step`` rows at a time, the best kept."""
    n_r = X.shape[1]
    total = np.empty((min(step, r1 - r0), n_r), dtype=np.float32)
    better = np.empty(total.shape, dtype=bool)
    for i0 in range(r0, r1, step):
        i1 = min(r1, i0 + step)
        tot, bet = total[: i1 - i0], better[: i1 - i0]
        for k, s_of_t in enumerate(shifts):
            np.copyto(tot, X[off + i0 : off + i1])  # t = 0: every line starts at its own cell (shift 0)
            for t, s in enumerate(s_of_t[1:], start=1):
                # target rows i (band row off + i) with a query t frames back inside the band
                lo = max(i0, t - off)
                c0, c1 = max(0, s), min(n_r, n_r + s)
                if lo < i1 and c0 < c1:
                    tot[lo - i0 :, c0:c1] += X[off + lo - t : off + i1 - t, c0 - s : c1 - s]
            if k == 0:
                best[i0:i1] = tot
            else:
                np.less(tot, best[i0:i1], out=bet)
                np.copyto(best[i0:i1], tot, where=bet)
                which[i0:i1][bet] = k


def line_search32(rows: np.ndarray, first: int, n_new: int, length: int,
                  speeds: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Sequence scores of the last ``n_new`` rows of a band of contrast-normalised rows.

    Row i of ``rows`` is query ``first + i``; the line of speed v ending at (q, r) runs through
    ``(q − t, r − ⌊v·t + ½⌋)``, t = 0 … L − 1, and a point before query 0 or beyond either end of
    the reference counts as 0 (:func:`famcli.analysis.sequences.sequence_scores` with ``outside=0``).
    The band must hold the L − 1 rows before the new ones, or begin at query 0.

    Returns
    -------
    scores : ndarray (n_new, n_reference) float32
        Minus the best line's mean.
    speed_index : ndarray (n_new, n_reference) int8/int16
        Position in ``speeds`` of the best line (the first one on ties).
    """
    X = np.asarray(rows, dtype=np.float32)
    n_band, n_r = X.shape
    off = n_band - n_new  # band rows before the first new row
    if first > 0 and off < length - 1:
        raise ValueError("the band holds fewer than L − 1 rows before its new rows, and does not begin at query 0")
    v_all = [float(v) for v in speeds]
    shifts = [[int(np.floor(v * t + 0.5)) for t in range(length)] for v in v_all]
    best = np.empty((n_new, n_r), dtype=np.float32)
    which = np.zeros((n_new, n_r), dtype=np.int8 if len(v_all) < 128 else np.int16)
    step = max(1, _LINE_TILE_BYTES // (4 * max(1, n_r)))
    tiles = -(-n_new // step)
    from famcli.infra.threads import pool_threads, thread_pool

    threads = max(1, min(pool_threads(), tiles))
    if threads == 1:
        _search_rows(X, off, 0, n_new, shifts, best, which, step)
    else:  # numpy's adds release the GIL; each thread owns whole tiles of rows
        per = -(-tiles // threads) * step
        jobs = [thread_pool("seqslam", threads).submit(_search_rows, X, off, a, min(n_new, a + per), shifts, best,
                                                       which, step) for a in range(0, n_new, per)]
        for job in jobs:
            job.result()
    best /= np.float32(-length)  # −(sum / L), as the reference's minus the mean
    return best, which
