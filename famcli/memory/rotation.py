"""Panoramic rotation scan (the RIDF of BoB robotics, Baddeley et al.'s perfect memory).

For one unwrapped panorama ``view`` (h, w) and n stored panoramas ``stored`` (n, h, w),
the difference for every column rotation ``k`` (0 ≤ k < w)::

    D[i, k] = Σ_{r,c} (view[r, (c − k) mod w] − stored[i, r, c])²        (metric "ssd")
            = |view|² + |stored_i|² − 2 C[i, k]

where ``np.roll(view, k, axis=1)`` is the rotated view and C the circular
cross-correlation along the columns, computed with a real FFT per row and
summed over rows: ``C[i] = irfft(Σ_r conj(rfft(view_r)) · rfft(stored_i,r))``.
:class:`RotationScanner` keeps the stored spectra, so each scan costs one
small FFT, one batched complex product and one inverse FFT.

The mean absolute difference (metric "mad", BoB's default) has no such
shortcut: it is w times the work of one perfect-memory comparison. When the
panoramas are 8-bit (uint8 images, or raw pixels k/255 as famcli encodes them)
the scanner keeps them as uint8 levels and computes the sums of absolute
differences exactly in integers with OpenCV's SIMD L1 kernel
(``cv2.batchDistance``, NORM_L1, int32): all w rolled views, built by one
strided gather of the view's windows into a preallocated buffer, against blocks of
stored panoramas that stay in cache, the blocks split over the CPU threads
(OpenCV releases the GIL). Other values take a blocked numpy path in the
scanner's dtype.

Sign convention (docs/architecture.md §3: heading 0 at the centre column, increasing towards
smaller columns): a view taken with the heading turned by θ counter-clockwise
from the stored one equals ``np.roll(stored, θ·w/360, axis=1)``. The best
shift ``k`` rolls the view back onto the stored panorama, so the view's
heading relative to the stored one is ``−k·360/w`` degrees (wrapped to
[−180, 180)).
"""

from __future__ import annotations

import os

import numpy as np

from famcli.infra.blas import one_blas_thread
from famcli.infra.threads import thread_pool
from famcli.infra.errors import InputError, ParameterError

__all__ = ["RotationScanner", "rotational_scan", "best_rotation", "shift_to_heading_offset_deg", "roll_indices"]

_METRICS = ("ssd", "mad")
# Stored panoramas per cv2.batchDistance call. Its Python binding only offers the K-nearest form
# (K = 0 trips an assertion in OpenCV 5.1), which keeps each row's K distances sorted: O(K²) per
# rolled view, negligible at K = 16 against the K·h·w byte differences; the block (≤ 16·h·w bytes)
# stays in cache while the rolled views stream past it.
_MAD_BLOCK = 16
# Byte differences per scan above which the stored blocks are split over threads (below, the
# hand-off costs more than a second core gains; 90×17 vs 100 is 14 M).
_THREADS_ABOVE = 1 << 24
# A float value counts as the 8-bit level q / scale when within this many levels of it.
_LEVEL_TOL = 1e-3


def roll_indices(height_px: int, width_px: int) -> np.ndarray:
    """Flat indices (w, h·w) of every column rotation of an (h, w) panorama.

    ``view.ravel()[idx[k]]`` equals ``np.roll(view, k, axis=1).ravel()``: one
    gather gives all w rotations at once.
    """
    h, w = int(height_px), int(width_px)
    cols = (np.arange(w)[None, :] - np.arange(w)[:, None]) % w  # (k, c) → (c − k) mod w
    return (np.arange(h)[None, :, None] * w + cols[:, None, :]).reshape(w, h * w)


def _rotations(view: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Every column rotation of ``view`` (h, w) as rows (w, h·w): row k is ``np.roll(view, k, axis=1).ravel()``.

    Row k is the window ``[w − k, 2w − k)`` of the view written twice side by
    side: one strided gather of all windows, no index array of w²·h entries.
    """
    h, w = view.shape
    doubled = np.concatenate([view, view], axis=1)
    windows = np.lib.stride_tricks.sliding_window_view(doubled, w, axis=1)  # (h, w + 1, w)
    if out is None:
        out = np.empty((w, h * w), dtype=view.dtype)
    out.reshape(w, h, w)[...] = windows[:, w - np.arange(w)].transpose(1, 0, 2)
    return out


def _levels(A: np.ndarray, scale: float | None = None) -> tuple[np.ndarray, float] | None:
    """8-bit levels of A: (uint8 array q, scale) with A = q / scale, or None if A is not 8-bit.

    ``scale`` is 1 (values 0…255) or 255 (values k/255 on a 0–1 scale, as raw
    pixels are); None picks it from A's largest value.
    """
    if A.dtype == np.uint8:
        return (A, 1.0) if scale in (None, 1.0) else None
    if A.size == 0 or not np.issubdtype(A.dtype, np.number) or np.issubdtype(A.dtype, np.complexfloating):
        return None
    if scale is None:
        top = float(A.max())
        scale = 255.0 if top <= 1.0 else 1.0
    scaled = A * scale if scale != 1.0 else A
    q = np.rint(scaled)
    if not (q.min() >= 0 and q.max() <= 255) or float(np.abs(scaled - q).max()) > _LEVEL_TOL:
        return None
    return q.astype(np.uint8), scale


def shift_to_heading_offset_deg(shift_px, width_px: int) -> np.ndarray:
    """Heading of the view relative to the stored panorama (deg, [−180, 180)) for a best shift."""
    deg = -np.asarray(shift_px, dtype=np.float64) * 360.0 / width_px
    return (deg + 180.0) % 360.0 - 180.0


def _as_panoramas(stored) -> np.ndarray:
    S = np.asarray(stored)
    if S.ndim == 2:
        S = S[None]
    if S.ndim != 3:
        raise ParameterError("stored", f"stored panoramas must be (n, h, w) greyscale; got shape {S.shape}")
    return S


class RotationScanner:
    """Stored unwrapped panoramas, ready for rotation scans.

    Parameters
    ----------
    stored : ndarray (n, h, w)
        Greyscale unwrapped panoramas (or any per-pixel values, e.g. raw
        pixels scaled to [0, 1]); columns span 360°.
    dtype : numpy dtype, default float32
        Precision of the spectra and products (float64 for exact reference use).
    n_threads : int, optional
        Threads of large MAD scans (default: OpenCV's thread count,
        ``cv2.getNumThreads()``, which ``cv2.setNumThreads`` lowers).

    Notes
    -----
    8-bit panoramas (uint8, or values k/255 within 1e-3 of a level) are kept
    as uint8 levels: the MAD scan is then exact (an integer sum of absolute
    differences, divided by the pixel count and the scale once). The float
    copy and the spectra for the SSD scan are made on its first use. A scanner
    reuses its buffers from scan to scan: give each thread its own.
    """

    def __init__(self, stored, dtype=np.float32, n_threads: int | None = None):
        S = _as_panoramas(stored)
        if S.shape[0] == 0:
            raise InputError("no stored panoramas to scan against")
        self.dtype = np.dtype(dtype)
        self.n_stored, self.height, self.width = S.shape
        self.n_threads = n_threads
        self._source = S
        # int32 sums must not overflow: 255 · h · w < 2³¹ (panoramas under 8.4 megapixels).
        levels = _levels(S) if 255 * self.height * self.width < 2**31 else None
        self._levels, self._scale = (None, None) if levels is None else (np.ascontiguousarray(levels[0]), levels[1])
        self._rolled_u8 = None  # (w, h·w) uint8 buffer, made on the first 8-bit MAD scan
        self._spec = None

    @property
    def stored(self) -> np.ndarray:
        """The stored panoramas (n, h, w) in the scanner's dtype."""
        if getattr(self, "_stored", None) is None:
            self._stored = self._source.astype(self.dtype, copy=False)
        return self._stored

    def _spectra(self) -> tuple[np.ndarray, np.ndarray]:
        if self._spec is None:
            ctype = np.result_type(self.dtype, np.complex64)
            # Spectra laid out (frequency, stored, row): one batched matrix-vector product per frequency.
            import scipy.fft  # on use: scipy costs every command's start 0.2 s

            spec = scipy.fft.rfft(self.stored, axis=2)
            self._spec = np.ascontiguousarray(spec.transpose(2, 0, 1), dtype=ctype)
            self._sq_norms = np.einsum("nij,nij->n", self.stored, self.stored, dtype=np.float64)
        return self._spec, self._sq_norms

    def _check_view(self, view) -> np.ndarray:
        V = np.asarray(view)
        if V.shape != (self.height, self.width):
            raise InputError(
                f"a panorama of {V.shape[::-1] if V.ndim == 2 else V.shape} cannot be scanned against stored "
                f"panoramas of {self.width}x{self.height} (width x height)"
            )
        return V

    def scan(self, view, metric: str = "ssd") -> np.ndarray:
        """Differences (n_stored, w) of every rotation of ``view`` against every stored panorama."""
        if metric not in _METRICS:
            raise ParameterError("metric", f"unknown rotation-scan metric {metric!r} (known: {', '.join(_METRICS)})")
        V = self._check_view(view)
        if metric == "mad":
            levels = None if self._levels is None else _levels(V, self._scale)
            if levels is not None:
                return self.sad_levels(levels[0]) / (self._scale * self.height * self.width)
            return self._scan_mad_float(V.astype(self.dtype, copy=False))
        import scipy.fft

        V = V.astype(self.dtype, copy=False)
        spec, sq_norms = self._spectra()
        Vf = np.conj(scipy.fft.rfft(V, axis=1)).T[:, :, None]  # (f, h, 1)
        with one_blas_thread():  # many tiny products: threads only add hand-off cost
            prod = np.matmul(spec, Vf)[:, :, 0]  # (f, n): Σ_r S_i,r(f) conj(V_r(f))
        corr = scipy.fft.irfft(prod.T, n=self.width, axis=1)  # (n, w)
        v_sq = float(np.einsum("ij,ij->", V, V, dtype=np.float64))
        D = (v_sq + sq_norms)[:, None] - 2.0 * corr
        np.maximum(D, 0.0, out=D)
        return D

    @property
    def is_8bit(self) -> bool:
        """Whether the stored panoramas are kept as uint8 levels (exact integer MAD scans)."""
        return self._levels is not None

    def sad_levels(self, view_levels: np.ndarray) -> np.ndarray:
        """Sums of absolute differences (n_stored, w) int64 of the 8-bit view's rotations, in levels.

        ``view_levels`` (h, w) uint8 is on the stored panoramas' scale;
        ``out[i, k] = Σ |np.roll(view, k, axis=1) − stored_i|`` exactly.
        """
        import cv2

        if self._levels is None:
            raise InputError("the stored panoramas are not 8-bit; integer sums of absolute differences need 8-bit levels")
        n, w = self.n_stored, self.width
        n_px = self.height * w
        if self._rolled_u8 is None:
            self._rolled_u8 = np.empty((w, n_px), dtype=np.uint8)
            self._sad_t = np.empty((w, n), dtype=np.int32)
        R, out = self._rolled_u8, self._sad_t
        _rotations(np.asarray(view_levels, dtype=np.uint8), out=R)
        stored = self._levels.reshape(n, n_px)

        def blocks(a0: int, a1: int) -> None:
            for a in range(a0, a1, _MAD_BLOCK):
                block = stored[a : min(a + _MAD_BLOCK, a1)]
                dist, order = cv2.batchDistance(R, block, cv2.CV_32S, normType=cv2.NORM_L1, K=len(block))
                np.put_along_axis(out[:, a : a + len(block)], order, dist, axis=1)

        threads = self.n_threads if self.n_threads is not None else cv2.getNumThreads()
        threads = max(1, min(int(threads), os.cpu_count() or 1, -(-n // _MAD_BLOCK)))
        if threads == 1 or n * w * n_px < _THREADS_ABOVE:
            blocks(0, n)
        else:
            per = -(-n // (threads * _MAD_BLOCK)) * _MAD_BLOCK  # whole blocks per thread
            jobs = [thread_pool("mad", threads).submit(blocks, a, min(a + per, n)) for a in range(0, n, per)]
            for job in jobs:
                job.result()
        return out.T.astype(np.int64)

    def _scan_mad_float(self, V: np.ndarray) -> np.ndarray:
        """MAD of non-8-bit values: blocks of stored panoramas, preallocated buffers, numpy."""
        n, w = self.n_stored, self.width
        n_px = self.height * w
        rolled = _rotations(V)  # (w, h·w)
        flat = self.stored.reshape(n, n_px)
        out = np.empty((n, w))
        step = max(1, (1 << 18) // max(1, n_px * flat.itemsize))
        buf = np.empty((min(step, n), n_px), dtype=np.result_type(flat, rolled))
        for a in range(0, n, step):
            block = flat[a : a + step]
            d = buf[: len(block)]
            for k in range(w):
                np.subtract(block, rolled[k], out=d)
                np.abs(d, out=d)
                out[a : a + len(block), k] = d.sum(axis=1)
        out /= n_px
        return out

    def best(self, view, metric: str = "ssd") -> tuple[int, int, float, float]:
        """Best stored panorama and rotation: (index, shift_px, heading_offset_deg, difference)."""
        D = self.scan(view, metric)
        i, k = np.unravel_index(int(np.argmin(D)), D.shape)
        return int(i), int(k), float(shift_to_heading_offset_deg(k, self.width)), float(D[i, k])


def rotational_scan(view, stored, metric: str = "ssd") -> np.ndarray:
    """Differences of every column rotation of ``view`` (h, w) against ``stored`` (n, h, w).

    Parameters
    ----------
    view : ndarray (h, w)
        One unwrapped panorama.
    stored : ndarray (n, h, w) or RotationScanner
        Stored panoramas (a :class:`RotationScanner` reuses their spectra).
    metric : {"ssd", "mad"}
        Sum of squared differences (FFT cross-correlation) or mean absolute difference.

    Returns
    -------
    ndarray (n, w) float64
        ``D[i, k]`` compares ``np.roll(view, k, axis=1)`` with ``stored[i]``.
    """
    scanner = stored if isinstance(stored, RotationScanner) else RotationScanner(stored, dtype=np.float64)
    return scanner.scan(view, metric)


def best_rotation(view, stored, metric: str = "ssd") -> tuple[int, int, float]:
    """Best match over stored panoramas and rotations.

    Returns
    -------
    index : int
        The stored panorama with the smallest difference.
    shift_px : int
        The column roll ``k`` of the view (``np.roll(view, k, axis=1)``) that matches it best.
    heading_offset_deg : float
        The view's heading relative to that stored panorama, counter-clockwise
        positive, in [−180, 180): ``−k·360/w``.
    """
    scanner = stored if isinstance(stored, RotationScanner) else RotationScanner(stored, dtype=np.float64)
    i, k, off, _ = scanner.best(view, metric)
    return i, k, off
