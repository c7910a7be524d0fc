"""Raw pixels (thesis §6-2-1): greyscale, downscaled with INTER_AREA, scaled to [0, 1].

For an image resized from (H, W) to (h, w) with ``cv2.INTER_AREA`` each output
pixel is the area-weighted mean of the input pixels under it (for integer
factors: the plain block mean), so the vector is

    v[r·w + c] = mean(gray[block(r, c)]) / 255,   r < h, c < w   (row-major)

with ``gray = cv2.cvtColor(rgb, COLOR_RGB2GRAY)`` (0.299 R + 0.587 G + 0.114 B,
rounded to uint8). With ``normalise="zscore"`` each vector then becomes
``(v - mean(v)) / sd(v)`` (:func:`famcli.features.base.zscore_rows`), invariant
to a brightness change a·I + b (a > 0). Thesis sizes: 48×32 (simulation), 64×36 (Cyberzoo rotation),
64×48 (Cyberzoo translation), 16×12 (Infomax).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from famcli.camera import size_keeping_aspect, warn_aspect_change
from famcli.infra.errors import ParameterError
from famcli.features.area import area_resize_windows
from famcli.features.base import (Representation, as_batch, check_normalise, check_uint8, clahe_batch, register,
                                  zscore_rows)

__all__ = ["RawPixels", "gray_batch", "resize_batch", "check_size", "shared_window_cells", "SharedWindowCells",
           "resized_windows"]


def gray_batch(images) -> np.ndarray:
    """A batch as greyscale uint8 (n, h, w).

    (n, h, w, 3) RGB batches are converted with ``cv2.COLOR_RGB2GRAY`` in one
    call; (n, h, w) batches are greyscale already; a 2-D array is one image.
    """
    arr = check_uint8(as_batch(images))
    if arr.ndim == 3:
        return arr
    if arr.ndim == 4 and arr.shape[-1] == 3:
        n, h, w, _ = arr.shape
        if n == 0:
            return np.empty((0, h, w), np.uint8)
        # One cvtColor call over the whole batch: stack the images vertically.
        flat = np.ascontiguousarray(arr).reshape(n * h, w, 3)
        return cv2.cvtColor(flat, cv2.COLOR_RGB2GRAY).reshape(n, h, w)
    raise ParameterError("images", f"expected images (n, h, w) or (n, h, w, 3), got shape {arr.shape}")


def resize_batch(gray: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
    """Resize a greyscale batch (n, h, w) to ``size`` = (width, height) with INTER_AREA.

    ``size`` None (or equal to the image size) returns the batch unchanged; a
    height of None keeps the images' aspect ratio. A resize that changes the
    aspect ratio by more than 2 % is a warning (once per pair of shapes).
    """
    if size is None:
        return gray
    w, h = size_keeping_aspect(size, (gray.shape[2], gray.shape[1]))
    if gray.shape[1:] == (h, w):
        return gray
    warn_aspect_change((gray.shape[2], gray.shape[1]), (w, h), "representation")
    out = np.empty((len(gray), h, w), dtype=gray.dtype)
    for i, img in enumerate(gray):  # one OpenCV call per image, vectorised inside
        out[i] = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    return out


def check_size(size, param: str = "size") -> tuple[int, int] | None:
    """``size`` as (width, height) positive ints, or None; else a :class:`ParameterError`."""
    if size is None:
        return None
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ParameterError(param, f"{param} must be (width, height), got {size!r}") from None
    if w <= 0 or h <= 0:
        raise ParameterError(param, f"{param} must be positive, got {w}x{h}")
    return w, h


class SharedWindowCells:
    """The INTER_AREA cells of every window of a frame, one resize per column remainder (:func:`shared_window_cells`).

    Iterating gives ``(frame, windows, first)`` per remainder: the frame's columns from the remainder on, resized
    (h_out × cells, uint8), the indices of the windows with that remainder, and each one's first output column;
    a window's pixels are ``frame[:, first:first + w_out]``. ``window_shape`` is (h_out, w_out).
    """

    def __init__(self, gray: np.ndarray, starts: np.ndarray, period: tuple[int, int], window_shape: tuple[int, int]):
        self.gray, self.starts, self.window_shape = gray, starts, window_shape
        self.period_px, self.period_cells = period

    def __iter__(self):
        h_out = self.window_shape[0]
        p, q = self.period_px, self.period_cells
        remainder = self.starts % p
        for r in np.unique(remainder):
            n = (self.gray.shape[1] - r) // p
            frame = self.gray[:, r : r + n * p]
            if frame.shape != (h_out, n * q):
                frame = cv2.resize(frame, (n * q, h_out), interpolation=cv2.INTER_AREA)
            these = np.flatnonzero(remainder == r)
            yield frame, these, (self.starts[these] - r) // p * q


def _dyadic_scale(width_px: int, w_out: int) -> bool:
    """Whether OpenCV's column scale for ``width_px`` → ``w_out`` (1 / (w_out / width_px), in double) is exactly
    width_px / w_out with at most 20 binary places, so that every cell edge it computes, dx · scale, is exact."""
    scale = 1.0 / (w_out / width_px)
    return scale * w_out == width_px and (scale * 2**20).is_integer()


def _window_geometry(image: np.ndarray, starts: np.ndarray, width_px: int, size: tuple[int, int] | None):
    """(grey frame, starts, (w_out, h_out)) of a step's windows shrunk to ``size``, or None for no size, an
    enlargement or windows outside the frame (a resize that changes the aspect ratio warns, as ``encode`` does)."""
    image = np.asarray(image)
    starts = np.asarray(starts, dtype=np.int64)
    if size is None or image.ndim not in (2, 3) or len(starts) == 0:
        return None
    gray = gray_batch(image[None])[0]
    height, width = gray.shape
    w_out, h_out = size_keeping_aspect(size, (width_px, height))
    if not 0 < w_out <= width_px or not 0 < h_out <= height or starts.min() < 0 or starts.max() + width_px > width:
        return None
    if (h_out, w_out) != (height, width_px):
        warn_aspect_change((width_px, height), (w_out, h_out), "representation")
    return gray, starts, (w_out, h_out)


def shared_window_cells(image: np.ndarray, starts: np.ndarray, width_px: int,
                        size: tuple[int, int] | None) -> SharedWindowCells | None:
    """The resized windows of a homing step from a few resizes of the whole frame, or None where that does not apply.

    INTER_AREA gives each output column of a window the columns from x0 + i·s to x0 + (i + 1)·s, s = width_px /
    w_out, with weights set by where those edges fall. When s is exact in binary (5, 1.25, 1.375 …: see
    :func:`_dyadic_scale`), windows whose x0 differ by p = width_px / gcd(width_px, w_out) columns see the same
    edges, p columns holding q = w_out / gcd output columns: one resize of the whole frame per remainder of x0
    modulo p (at most p) holds every window's columns, computed by the same OpenCV arithmetic from the same
    pixels and weights, so each window's pixels are those of ``cv2.resize`` of its crop, byte for byte
    (tests/test_homing.py). The rows are the same for every window. None for other scales, no size, an
    enlargement, or windows outside the frame.
    """
    return _shared_cells(_window_geometry(image, starts, width_px, size), width_px)


def _shared_cells(geometry, width_px: int) -> SharedWindowCells | None:
    if geometry is None or not _dyadic_scale(width_px, geometry[2][0]):
        return None
    gray, starts, (w_out, h_out) = geometry
    g = math.gcd(width_px, w_out)
    return SharedWindowCells(gray, starts, (width_px // g, w_out // g), (h_out, w_out))


def resized_windows(image: np.ndarray, starts: np.ndarray, width_px: int,
                    size: tuple[int, int] | None) -> np.ndarray | None:
    """Every window ``image[:, x0:x0 + width_px]`` (x0 in ``starts``) in greyscale, resized to ``size`` with
    INTER_AREA: (n, h_out, w_out) uint8, byte for byte ``resize_batch`` of the crops. From a few resizes of the
    whole frame where the column scale is exact in binary (:func:`shared_window_cells`), else from one
    batched overlap resize (:func:`famcli.features.area.area_resize_windows`); None where neither applies."""
    geometry = _window_geometry(image, starts, width_px, size)
    cells = _shared_cells(geometry, width_px)
    if cells is not None:
        small = np.empty((len(cells.starts), *cells.window_shape), dtype=np.uint8)
        for frame, these, first in cells:
            small[these] = np.moveaxis(frame[:, first[:, None] + np.arange(cells.window_shape[1])], 1, 0)
        return small
    return None if geometry is None else area_resize_windows(geometry[0], geometry[1], width_px, geometry[2])


@register
class RawPixels(Representation):
    """Greyscale pixels resized to ``size`` = (width, height) with INTER_AREA, divided by 255.

    Parameters
    ----------
    size : (int, int) or None
        Output (width, height) in pixels; None keeps the frame size.
    normalise : {"none", "zscore", "clahe"}
        ``zscore``: each vector minus its mean, divided by its s.d. (a constant image gives zeros);
        ``clahe``: the resized 8-bit image equalised by CLAHE first (:func:`famcli.features.base.clahe_batch`).

    ``encode`` returns (n, width·height) float32 in [0, 1] (z-scored: mean 0,
    s.d. 1), rows of the image concatenated (row-major).
    """

    name = "raw"

    def __init__(self, size: tuple[int, int] | None = (64, 36), normalise: str = "none"):
        self.size = check_size(size)
        self.normalise = check_normalise(normalise)

    def encode(self, images, first_index: int = 0) -> np.ndarray:
        small = resize_batch(gray_batch(images), self.size)
        if self.normalise == "clahe":
            small = clahe_batch(small)
        out = small.reshape(len(small), -1).astype(np.float32)
        out /= np.float32(255.0)
        return zscore_rows(out) if self.normalise == "zscore" else out

    def encode_windows(self, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
        """Vectors (n, d) of the windows ``image[:, x0:x0 + width_px]`` for x0 in ``starts``, equal to ``encode``
        of the crops, byte for byte (:func:`resized_windows`; where it does not apply, each crop is encoded)."""
        small = resized_windows(image, starts, width_px, self.size)
        if small is None:
            return super().encode_windows(image, starts, width_px)
        if self.normalise == "clahe":
            small = clahe_batch(small)
        out = small.reshape(len(small), -1).astype(np.float32)
        out /= np.float32(255.0)
        return zscore_rows(out) if self.normalise == "zscore" else out

    def get_params(self) -> dict[str, Any]:
        # "normalise" is recorded only when set, so memories built before it existed still match.
        params = {"name": self.name, "size": None if self.size is None else list(self.size)}
        if self.normalise != "none":
            params["normalise"] = self.normalise
        return params

    def describe(self) -> str:
        label = "raw" if self.size is None else f"raw {self.size[0]}x{self.size[1]}"
        return label if self.normalise == "none" else f"{label} {self.normalise}"

    def __repr__(self) -> str:
        return f"RawPixels(size={self.size}, normalise={self.normalise!r})"
