"""The nearest texton of every patch, fast and exact: the kernels of texton histograms.

Scores are one float32 BLAS product of the augmented textons ``[t, −½‖t‖²]`` with the patches (and a row
of ones), in chunks of image rows that stay in cache (:func:`chunk_scores`); where the two best float32
scores of a patch lie within :func:`tie_gap` of each other the patch is scored again in float64, so every
label is the float64 argmax, first on ties (:func:`best_textons`) — what the exported C computes too.
:func:`full_counts` counts the labels over every patch of an image, in threads by bands of rows.
"""

from __future__ import annotations

import threading

import numpy as np

from famcli.infra.threads import thread_pool

__all__ = ["tie_gap", "best_textons", "chunk_scores", "full_counts", "band_counts", "CHUNK_PATCHES"]

#: Patches per chunk in the full-patch histogram (working set ≈ 1 MB, in cache).
CHUNK_PATCHES = 8192


def tie_gap(aug: np.ndarray) -> float:
    """A bound on how far a float32 score difference can be from the exact one (patches 0–255).

    A dot product of n = d + 1 terms rounds by at most n·2⁻²⁴·Σ|terms| (Higham's γₙ); with
    patch values ≤ 255 a texton's Σ|terms| ≤ 255·Σ|t/255| + |−½‖t‖²|. Twice that (two scores)
    is the bound, doubled again for safety.
    """
    n = aug.shape[1]
    terms = 255.0 * np.abs(aug[:, :-1].astype(np.float64)).sum(axis=1) + np.abs(aug[:, -1].astype(np.float64))
    return 4.0 * n * 2.0 ** -24 * float(terms.max()) if len(terms) else 0.0


def best_textons(S: np.ndarray, B: np.ndarray, aug: np.ndarray) -> np.ndarray:
    """The nearest texton of each patch: the argmax (first on ties) of the scores S (K, n) = aug @ B.

    ``B`` (d + 1, n) holds the patches (0–255, float32) and a row of ones; ``S`` is overwritten. Where the
    two best float32 scores lie within :func:`tie_gap` of each other the float32 rounding could decide, so
    those patches are scored again in float64: every label is the float64 argmax, which the exported C
    (famcli export c) computes too.
    """
    best = S.argmax(axis=0)
    K, n = S.shape
    if K > 1 and n:
        cols = np.arange(n)
        first = S[best, cols]
        S[best, cols] = -np.inf  # S is scratch: the runner-up is the next maximum
        close = np.flatnonzero(first - S.max(axis=0) <= tie_gap(aug))
        if len(close):
            best[close] = (aug.astype(np.float64) @ B[:, close].astype(np.float64)).argmax(axis=0)
    return best


class _Scratch(threading.local):
    """Per-thread scratch arrays of the all-patch counts, kept between frames.

    A fresh (K, 8192) score matrix per chunk costs more in page faults than its
    float32 product does (measured: 4.7 → 2.2 ms per 240×160 frame), so each
    thread reuses its buffers; they are at most a few MB.
    """

    def take(self, name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
        """A C-contiguous array of ``shape`` over this thread's buffer ``name`` (contents undefined)."""
        size = int(np.prod(shape))
        buf = getattr(self, name, None)
        if buf is None or buf.dtype != dtype or buf.size < size:
            buf = np.empty(size, dtype=dtype)
            setattr(self, name, buf)
        return buf[:size].reshape(shape)


_scratch = _Scratch()


def chunk_scores(img: np.ndarray, p: int, aug: np.ndarray, rows: tuple[int, int] | None = None,
                  f: np.ndarray | None = None):
    """Scores (K, n_chunk) = aug @ [patches; 1] for every p × p patch, in chunks of image rows, with the patches.

    The patch matrix B is built transposed — one row per (dy, dx[, c]) offset, a
    contiguous slice copy of the image, plus a row of ones — so each chunk's
    scores come from one float32 product. Patches are in row-major corner order.
    ``rows`` = (first, end) limits the patch rows (default all); ``f`` is the
    image as float32 if already converted. Yields (scores, B); both are this
    thread's scratch, overwritten by the next chunk.
    """
    K, d1 = aug.shape
    f = img.astype(np.float32) if f is None else f
    hp, wp = img.shape[0] - p + 1, img.shape[1] - p + 1
    first, end = (0, hp) if rows is None else rows
    rows_per_chunk = max(1, CHUNK_PATCHES // wp)
    colour = img.ndim == 3
    for r0 in range(first, end, rows_per_chunk):
        r1 = min(end, r0 + rows_per_chunk)
        n = (r1 - r0) * wp
        B = _scratch.take("patches", (d1, n), np.float32)
        B[-1] = 1.0
        Bv = B[:-1].reshape(d1 - 1, r1 - r0, wp)
        k = 0
        for dy in range(p):
            for dx in range(p):
                if colour:
                    for c in range(3):
                        Bv[k] = f[r0 + dy : r1 + dy, dx : dx + wp, c]
                        k += 1
                else:
                    Bv[k] = f[r0 + dy : r1 + dy, dx : dx + wp]
                    k += 1
        yield np.matmul(aug, B, out=_scratch.take("scores", (K, n), np.float32)), B


def full_counts(img: np.ndarray, p: int, aug: np.ndarray, n_threads: int = 1) -> np.ndarray:
    """Texton counts (K,) over every p × p patch of one image (labels as :func:`best_textons` gives them).

    Each patch's best texton is found with a column maximum and, per texton, a count of the patches
    whose score lies within :func:`tie_gap` of it (faster than an argmax); patches with two such
    candidates (a tie, or a gap float32 could get wrong) are recounted with the float64 argmax, which
    picks the lowest index — the labels of :func:`best_textons`.
    With ``n_threads`` > 1 the image's patch rows are split into that many bands
    counted in threads (the one-thread BLAS products and numpy's reductions
    release the GIL); the counts are integers, so the sum is the same.
    """
    hp, wp = img.shape[0] - p + 1, img.shape[1] - p + 1
    bands = max(1, min(int(n_threads), hp * wp // (2 * CHUNK_PATCHES)))
    if bands == 1:
        return band_counts(img, p, aug, (0, hp), None)
    f = img.astype(np.float32)
    rows_per_chunk = max(1, CHUNK_PATCHES // wp)
    per = -(-hp // (bands * rows_per_chunk)) * rows_per_chunk  # whole chunks per band
    jobs = [thread_pool("textons", bands).submit(band_counts, img, p, aug, (r, min(hp, r + per)), f) for r in range(0, hp, per)]
    return sum(job.result() for job in jobs)


def band_counts(img: np.ndarray, p: int, aug: np.ndarray, rows: tuple[int, int], f: np.ndarray | None) -> np.ndarray:
    K = aug.shape[0]
    counts = np.zeros(K, dtype=np.int64)
    gap, aug64T = tie_gap(aug), None
    # Candidates per column are summed as bytes (a tenth of an int32 sum's time) when K fits.
    count_dtype = np.uint8 if K < 256 else np.int32
    for S, B in chunk_scores(img, p, aug, rows, f):
        n = S.shape[1]
        # A texton is a candidate for a patch when its score is within the tie gap of the best one
        # (the threshold one float32 step lower, so it is never above first − gap exactly). A patch
        # with one candidate has its label; with more, float32 could decide it, and it is recounted.
        threshold = np.max(S, axis=0, out=_scratch.take("threshold", (n,), np.float32))
        threshold -= np.float32(gap)
        np.nextafter(threshold, np.float32(-np.inf), out=threshold)
        candidate = np.greater_equal(S, threshold, out=_scratch.take("candidate", (K, n), np.bool_))
        # One 1-D count per texton row is several times faster than count_nonzero(axis=1).
        c = np.array([np.count_nonzero(row) for row in candidate], dtype=np.int64)
        if int(c.sum()) != n:  # some patch has two candidates
            close = np.flatnonzero(candidate.view(np.uint8).sum(axis=0, dtype=count_dtype) > 1)
            aug64T = aug.T.astype(np.float64) if aug64T is None else aug64T
            c -= candidate[:, close].sum(axis=1)
            # (patches × K) scores: the argmax runs along contiguous rows (several times a column argmax's speed).
            c += np.bincount((B[:, close].T.astype(np.float64) @ aug64T).argmax(axis=1), minlength=K)
        counts += c
    return counts
