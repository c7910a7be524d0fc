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
shortcut; it is computed shift by shift, vectorised over the stored panoramas
and pixels (about w times the work of one perfect-memory comparison).

Sign convention (DESIGN §3: heading 0 at the centre column, increasing towards
smaller columns): a view taken with the heading turned by θ counter-clockwise
from the stored one equals ``np.roll(stored, θ·w/360, axis=1)``. The best
shift ``k`` rolls the view back onto the stored panorama, so the view's
heading relative to the stored one is ``−k·360/w`` degrees (wrapped to
[−180, 180)).
"""

from __future__ import annotations

import numpy as np
import scipy.fft

from famcli.errors import InputError, ParameterError
from famcli._blas import one_blas_thread

__all__ = ["RotationScanner", "rotational_scan", "best_rotation", "shift_to_heading_offset_deg"]

_METRICS = ("ssd", "mad")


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
    """

    def __init__(self, stored, dtype=np.float32):
        S = _as_panoramas(stored)
        if S.shape[0] == 0:
            raise InputError("no stored panoramas to scan against")
        self.dtype = np.dtype(dtype)
        self.stored = S.astype(self.dtype, copy=False)
        self.n_stored, self.height, self.width = S.shape
        ctype = np.result_type(self.dtype, np.complex64)
        # Spectra laid out (frequency, stored, row): one batched matrix-vector product per frequency.
        spec = scipy.fft.rfft(self.stored, axis=2)
        self._spec = np.ascontiguousarray(spec.transpose(2, 0, 1), dtype=ctype)
        self._sq_norms = np.einsum("nij,nij->n", self.stored, self.stored, dtype=np.float64)

    def _check_view(self, view) -> np.ndarray:
        V = np.asarray(view)
        if V.shape != (self.height, self.width):
            raise InputError(
                f"a panorama of {V.shape[::-1] if V.ndim == 2 else V.shape} cannot be scanned against stored "
                f"panoramas of {self.width}x{self.height} (width x height)"
            )
        return V.astype(self.dtype, copy=False)

    def scan(self, view, metric: str = "ssd") -> np.ndarray:
        """Differences (n_stored, w) of every rotation of ``view`` against every stored panorama."""
        if metric not in _METRICS:
            raise ParameterError("metric", f"unknown rotation-scan metric {metric!r} (known: {', '.join(_METRICS)})")
        V = self._check_view(view)
        if metric == "mad":
            return self._scan_mad(V)
        Vf = np.conj(scipy.fft.rfft(V, axis=1)).T[:, :, None]  # (f, h, 1)
        with one_blas_thread():  # many tiny products: threads only add hand-off cost
            prod = np.matmul(self._spec, Vf)[:, :, 0]  # (f, n): Σ_r S_i,r(f) conj(V_r(f))
        corr = scipy.fft.irfft(prod.T, n=self.width, axis=1)  # (n, w)
        v_sq = float(np.einsum("ij,ij->", V, V, dtype=np.float64))
        D = (v_sq + self._sq_norms)[:, None] - 2.0 * corr
        np.maximum(D, 0.0, out=D)
        return D

    def _scan_mad(self, V: np.ndarray) -> np.ndarray:
        out = np.empty((self.n_stored, self.width))
        n_px = self.height * self.width
        flat = self.stored.reshape(self.n_stored, n_px)
        for k in range(self.width):
            rolled = np.roll(V, k, axis=1).reshape(1, n_px)
            out[:, k] = np.abs(flat - rolled).sum(axis=1) / n_px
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
