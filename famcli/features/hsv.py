"""HSV colour histograms (thesis §6-2-3): hue and value histograms of the saturated pixels.

Each RGB uint8 pixel is converted with ``cv2.COLOR_RGB2HSV_FULL``, which gives
8-bit channels on the whole circle:

    V = max(R, G, B)                         (0..255)
    S = round(255 · (V − min(R, G, B)) / V)  (0..255; 0 where V = 0)
    H = round(256 · h / 360) mod 256         (0..255, h the hue angle in degrees)

A pixel is *selected* when its saturation on a 0–1 scale is at least
``min_saturation`` (thesis: 0.2), i.e. ``S ≥ ceil(255 · min_saturation)``
(S ≥ 51 for 0.2). With ``bins`` = B (thesis: 25) equal bins over each 8-bit
channel, a selected pixel falls into

    hue bin   floor(H · B / 256)     (bin k spans hue angles ≈ [k, k + 1) · 360°/B)
    value bin floor(V · B / 256)

The vector is the hue histogram followed by the value histogram (2B values),
each divided by the number of selected pixels n_sel, so that each half sums to 1
and the whole vector sums to 2 — the same rule as the thesis's texton
histograms ("each cluster is divided by the total number of patches"). An image
with no selected pixel (greyscale, or nothing saturated) gives all zeros.

A frame that keeps fewer than :data:`MIN_KEPT_FRACTION` (5 %) of its pixels
is a warning, once per run: its histogram is made of a handful of pixels, or
is empty (grey images stored as RGB keep none).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from famcli.infra.errors import InputError, ParameterError
from famcli.features.base import Representation, as_batch, check_uint8, register

__all__ = ["HsvHistogram", "saturation_threshold_u8", "MIN_KEPT_FRACTION"]

#: A frame keeping fewer of its pixels than this (saturation ≥ the threshold) is a warning.
MIN_KEPT_FRACTION = 0.05


def _check_kept(n_kept: np.ndarray, n_pixels: int, min_saturation: float) -> None:
    """Warn (once per run) when a frame keeps fewer than MIN_KEPT_FRACTION of its ``n_pixels``."""
    if n_pixels == 0 or len(n_kept) == 0:
        return
    fewest = float(np.min(n_kept)) / n_pixels
    if fewest < MIN_KEPT_FRACTION:
        from famcli.infra.progress import warn_once

        warn_once("hsv few kept", f"hsv: a frame keeps only {100 * fewest:.3g} % of its pixels (saturation >= {min_saturation:g}; "
             f"under {100 * MIN_KEPT_FRACTION:g} %): colourless frames give empty or near-empty histograms")


def saturation_threshold_u8(min_saturation: float) -> int:
    """The smallest 8-bit OpenCV saturation S with S / 255 ≥ ``min_saturation``."""
    # The tiny slack keeps 0.2 · 255 = 51 (exact in decimal, 51.000000000000007 in binary) at 51.
    return int(math.ceil(255.0 * float(min_saturation) - 1e-9))


@register
class HsvHistogram(Representation):
    """Hue and value histograms of the pixels with saturation ≥ ``min_saturation``.

    Parameters
    ----------
    bins : int
        Bins per channel (thesis: 25); the vector has ``2 * bins`` values.
    min_saturation : float
        Saturation threshold on a 0–1 scale (thesis: 0.2).

    ``encode`` needs RGB images (n, h, w, 3) uint8 and returns (n, 2·bins)
    float32: hue half then value half, each normalised by the number of
    selected pixels (each half sums to 1; zeros when no pixel is selected).
    """

    name = "hsv"

    def __init__(self, bins: int = 25, min_saturation: float = 0.2):
        bins = int(bins)
        if not 1 <= bins <= 256:
            raise ParameterError("bins", f"bins must be in 1..256, got {bins}")
        if not 0.0 <= float(min_saturation) <= 1.0:
            raise ParameterError("min_saturation", f"min_saturation is on a 0-1 scale, got {min_saturation}")
        self.bins = bins
        self.min_saturation = float(min_saturation)

    def encode(self, images, first_index: int = 0) -> np.ndarray:
        arr = as_batch(images)
        if arr.ndim != 4 or arr.shape[-1] != 3:
            raise InputError(f"the hsv representation needs colour (RGB) images, got an array of shape {arr.shape}")
        check_uint8(arr)
        b = self.bins
        s_min = saturation_threshold_u8(self.min_saturation)
        out = np.zeros((len(arr), 2 * b), dtype=np.float32)
        ranges = [0, 256]
        n_kept = np.zeros(len(arr), dtype=np.int64)
        for i, img in enumerate(arr):  # one set of OpenCV calls per image, vectorised inside
            hsv = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2HSV_FULL)
            # S >= s_min  <=>  S > s_min - 1 (one channel: faster than inRange on three)
            mask = cv2.threshold(cv2.extractChannel(hsv, 1), s_min - 1, 255, cv2.THRESH_BINARY)[1]
            n_sel = n_kept[i] = cv2.countNonZero(mask)
            if n_sel == 0:
                continue
            # One joint (hue, value) histogram; its margins are the two histograms. calcHist's
            # uniform bins over [0, 256) are exactly floor(x · b / 256).
            joint = cv2.calcHist([hsv], [0, 2], mask, [b, b], ranges * 2)
            out[i, :b] = joint.sum(axis=1)
            out[i, b:] = joint.sum(axis=0)
            out[i] /= np.float32(n_sel)
        _check_kept(n_kept, arr.shape[1] * arr.shape[2], self.min_saturation)
        return out

    def encode_windows(self, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
        """Histograms (n, 2B) of the windows ``image[:, x0:x0 + width_px]``, from one conversion.

        The image is converted to HSV once; each selected pixel (S ≥ the
        threshold) is counted in its column's hue and value bins, and a window's
        histogram is a difference of column cumulative sums: equal to
        :meth:`encode` of the crops.
        """
        image = np.asarray(image)
        if image.ndim != 3:
            return super().encode_windows(image, starts, width_px)  # greyscale: encode refuses it
        b = self.bins
        hsv = cv2.cvtColor(np.ascontiguousarray(check_uint8(image)), cv2.COLOR_RGB2HSV_FULL)
        h, w = hsv.shape[:2]
        sel = hsv[..., 1] >= saturation_threshold_u8(self.min_saturation)
        cols = np.broadcast_to(np.arange(w), (h, w))[sel]
        hue_bin = (hsv[..., 0][sel].astype(np.int64) * b) >> 8  # floor(H · B / 256)
        val_bin = (hsv[..., 2][sel].astype(np.int64) * b) >> 8
        per_col = np.zeros((w + 1, 2 * b), dtype=np.int64)  # row 0: the empty prefix
        per_col[1:] += np.bincount(cols * (2 * b) + hue_bin, minlength=w * 2 * b).reshape(w, 2 * b)
        per_col[1:] += np.bincount(cols * (2 * b) + b + val_bin, minlength=w * 2 * b).reshape(w, 2 * b)
        cum = np.cumsum(per_col, axis=0)
        starts = np.asarray(starts, dtype=np.int64)
        counts = cum[starts + width_px] - cum[starts]
        n_sel = counts[:, :b].sum(axis=1, keepdims=True)
        _check_kept(n_sel[:, 0], h * int(width_px), self.min_saturation)
        out = np.zeros(counts.shape, dtype=np.float32)
        np.divide(counts, n_sel, out=out, where=n_sel > 0, casting="unsafe")
        return out

    def get_params(self) -> dict[str, Any]:
        return {"name": self.name, "bins": self.bins, "min_saturation": self.min_saturation}

    def describe(self) -> str:
        return f"hsv {self.bins}+{self.bins} bins, S>={self.min_saturation:g}"

    def __repr__(self) -> str:
        return f"HsvHistogram(bins={self.bins}, min_saturation={self.min_saturation})"
