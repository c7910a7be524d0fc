"""Vertical-edge histograms (thesis §5-2-2): Sobel x-derivative, summed over each column.

The image is converted to greyscale (``cv2.COLOR_RGB2GRAY``), resized with
INTER_AREA to ``size`` = (w, h), and differentiated horizontally with the 3×3
Sobel kernel (``cv2.Sobel(dx=1, dy=0, ksize=3)``, OpenCV's default reflected
border ``BORDER_REFLECT_101``)::

    Gx = [-1 0 1; -2 0 2; -1 0 1] ⋆ gray

Vertical edges give large |Gx|. The representation is the column profile

    e[c] = Σ_r |Gx[r, c]|,   c < w

normalised to sum to 1 (a histogram of where the vertical edges are across the
view, independent of the overall contrast). An image without any vertical edge
gives all zeros. With ``normalise="zscore"`` the profile is z-scored instead
(minus its mean, over its s.d.; :func:`famcli.features.base.zscore_rows`), which
also centres it; a profile without edges stays all zeros. With the reflected border the first and last columns see a
mirrored neighbourhood, so their Gx is 0.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from famcli.features.base import Representation, check_normalise, register, zscore_rows
from famcli.infra.errors import ParameterError
from famcli.features.raw import check_size, gray_batch, resize_batch, resized_windows, shared_window_cells

__all__ = ["VerticalEdges"]


def _column_sums(gray: np.ndarray) -> np.ndarray:
    """Σ_r |Gx[r, c]| of one greyscale image (float64 sums of the float32 derivatives, in row order)."""
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    np.abs(gx, out=gx)
    return gx.sum(axis=0, dtype=np.float64)


def _column_sums_batch(small: np.ndarray) -> np.ndarray:
    """Σ_r |Gx[r, c]| of a stack of greyscale images (n, h, w), as float32: :func:`_column_sums` of each.

    Gx of uint8 pixels is an integer (|Gx| ≤ 1020) and so is every column sum (below 2²⁴ for h < 16,448), so
    integer arithmetic gives the float sums exactly. The border is OpenCV's BORDER_REFLECT_101: the first and
    last columns' Gx is 0, and the rows above the first and below the last are the second and the last but one.
    """
    n, _, w = small.shape
    out = np.zeros((n, w), dtype=np.float32)
    if w < 3:
        return out
    g = small.astype(np.int32)
    d = g[:, :, 2:] - g[:, :, :-2]  # the x-difference [-1 0 1] of the inner columns
    # numpy's "reflect" is REFLECT_101, and of one row it makes three copies, as OpenCV does
    d = np.pad(d, ((0, 0), (1, 1), (0, 0)), mode="reflect")
    gx = d[:, :-2] + 2 * d[:, 1:-1] + d[:, 2:]  # the smoothing [1 2 1] down the rows
    out[:, 1:-1] = np.abs(gx).sum(axis=1)
    return out


@register
class VerticalEdges(Representation):
    """Column profile of absolute Sobel x-derivatives, normalised to sum 1.

    Parameters
    ----------
    size : (int, int) or None
        (width, height) the greyscale image is resized to first (INTER_AREA);
        None keeps the frame size. The vector has ``width`` values.
    normalise : {"none", "zscore"}
        ``none``: the profile sums to 1 (recorded as ``sum``); ``zscore``: mean 0, s.d. 1.
    """

    name = "edges"

    def __init__(self, size: tuple[int, int] | None = (64, 36), normalise: str = "none"):
        self.size = check_size(size)
        self.normalise = check_normalise(normalise)
        if self.normalise == "clahe":
            raise ParameterError("normalise", "normalise clahe equalises raw pixels; an edge profile takes none or "
                                              "zscore")

    def encode(self, images, first_index: int = 0) -> np.ndarray:
        small = resize_batch(gray_batch(images), self.size)
        n, _, w = small.shape
        out = np.empty((n, w), dtype=np.float32)
        for i, img in enumerate(small):  # one OpenCV call per image
            out[i] = _column_sums(img)
        return self._normalised(out)

    def encode_windows(self, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
        """Vectors (n, w) of the windows ``image[:, x0:x0 + width_px]``, equal to ``encode`` of the crops.

        The windows' cells come from a few resizes of the whole frame (:func:`famcli.features.raw.shared_window_cells`),
        and so does the Sobel derivative: on uint8 pixels every Gx is an exact integer, whatever image it is
        computed in, so a window's inner columns are the frame's; its first and last columns see a reflected
        neighbourhood and are 0. The column sums add the same float32 values in the same row order. Other
        widths resize all windows in one batch (:func:`famcli.features.raw.resized_windows`) and differentiate
        them together in integers (:func:`_column_sums_batch`); where no batch applies, each crop is encoded.
        """
        cells = shared_window_cells(image, starts, width_px, self.size)
        if cells is None:
            small = resized_windows(image, starts, width_px, self.size)
            if small is None:
                return super().encode_windows(image, starts, width_px)
            return self._normalised(_column_sums_batch(small))
        w = cells.window_shape[1]
        out = np.empty((len(starts), w), dtype=np.float32)
        for frame, these, first in cells:
            out[these] = _column_sums(frame)[first[:, None] + np.arange(w)]
        out[:, [0, -1]] = 0.0
        return self._normalised(out)

    def _normalised(self, out: np.ndarray) -> np.ndarray:
        if self.normalise == "zscore":
            return zscore_rows(out)
        total = out.sum(axis=1, keepdims=True)
        np.divide(out, total, out=out, where=total > 0)
        out[total[:, 0] <= 0] = 0.0
        return out

    def get_params(self) -> dict[str, Any]:
        return {"name": self.name, "size": None if self.size is None else list(self.size), "normalise": "sum" if self.normalise == "none" else self.normalise}

    @classmethod
    def from_params(cls, params: dict[str, Any], dictionary=None) -> "VerticalEdges":
        recorded = params.get("normalise")
        return cls(size=params.get("size"), normalise="none" if recorded in (None, "sum") else recorded)

    def describe(self) -> str:
        label = "edges" if self.size is None else f"edges {self.size[0]}x{self.size[1]}"
        return label if self.normalise == "none" else f"{label} {self.normalise}"

    def __repr__(self) -> str:
        return f"VerticalEdges(size={self.size}, normalise={self.normalise!r})"
