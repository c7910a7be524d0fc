"""Heading strategies: which way is most familiar? (thesis §VII; Baddeley et al. 2012 §III).

Both strategies compare *stored parts* of views with a route memory:

- ``window`` (thesis): one forward image; windows as wide as the stored part
  (the centre third of a 90° view: 30°) slide across it in steps of
  ``step_px`` columns, placed symmetrically about the stored part's own
  position so that "straight on" is one of them. The best-matching window's
  centre column c is converted to a yaw offset with the pinhole model,
  ``yaw(c) − yaw(c_stored)``, where ``yaw(c) = atan((c_x − c) / f)``
  (:meth:`famcli.camera.Camera.column_to_yaw_deg`).
- ``scan`` (Baddeley): views are rendered at a fan of headings
  ``ψ + k·step`` with ``|k·step| ≤ width/2``; the stored part of each is
  scored and the most familiar heading wins.

Ties go to the smallest turn. A :class:`FamiliarityModel` pairs a
representation with a memory and times its two stages (encode, score).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from famcli.camera import Camera

__all__ = [
    "crop_bounds_px",
    "stored_part",
    "FamiliarityModel",
    "Decision",
    "WindowStrategy",
    "ScanStrategy",
    "make_strategy",
    "texton_window_histograms",
    "hsv_window_histograms",
]

Crop = str | tuple[float, float]


def crop_bounds_px(width_px: int, crop: Crop = "centre-third") -> tuple[int, int]:
    """Columns ``[x0, x1)`` of the stored part of a view ``width_px`` wide.

    ``crop`` is ``"centre-third"`` (thesis), ``"full"``, or ``(f0, f1)`` width
    fractions. The centre third is made as wide as ⌊w/3⌋ or ⌊w/3⌋+1, whichever
    leaves an even margin, so that its centre is exactly the image centre
    (no systematic steering bias).
    """
    if crop in ("full", None):
        return 0, int(width_px)
    if crop in ("centre-third", "center-third"):
        ww = width_px // 3
        if (width_px - ww) % 2:
            ww += 1
        x0 = (width_px - ww) // 2
        return x0, x0 + ww
    if isinstance(crop, str):
        raise ValueError(f"unknown crop {crop!r} (use centre-third, full, or two width fractions)")
    f0, f1 = (float(v) for v in crop)
    if not 0.0 <= f0 < f1 <= 1.0:
        raise ValueError(f"crop fractions must satisfy 0 <= f0 < f1 <= 1, got {crop}")
    x0, x1 = int(round(f0 * width_px)), int(round(f1 * width_px))
    return x0, max(x1, x0 + 1)


def stored_part(images: np.ndarray, crop: Crop = "centre-third") -> np.ndarray:
    """The stored columns of a batch of images (n, h, w[, 3]) (a view, not a copy)."""
    images = np.asarray(images)
    x0, x1 = crop_bounds_px(images.shape[2], crop)
    return images[:, :, x0:x1]


class FamiliarityModel:
    """A representation and a memory: ``fit(images)`` then ``score(images)`` (higher = more familiar).

    Parameters
    ----------
    representation : famcli.features.base.Representation
        Anything with ``encode(images) -> (n, d)`` and ``get_params()``.
    memory : famcli.memory.base.Memory
        Anything with ``fit(X)`` and ``score_samples(X)``.
    """

    def __init__(self, representation, memory):
        self.representation = representation
        self.memory = memory
        self.timings_s: dict[str, float] = {"encode": 0.0, "score": 0.0}
        self.calls = 0

    def fit(self, images: np.ndarray) -> "FamiliarityModel":
        """Encode and learn the (already cropped) training images."""
        X = self.representation.encode(np.ascontiguousarray(images))
        get_params = getattr(self.representation, "get_params", None)
        if get_params is not None and getattr(self.memory, "representation", "") is None:
            self.memory.representation = dict(get_params())  # the memory records how its vectors were made
        self.memory.fit(X)
        return self

    def score(self, images: np.ndarray) -> np.ndarray:
        """Familiarity of each image (n,); adds the encode and score times to ``timings_s``."""
        t0 = time.perf_counter()
        X = self.representation.encode(np.ascontiguousarray(images))
        return self._score_vectors(X, t0)

    def score_windows(self, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
        """Familiarity of the windows ``image[:, x0:x0 + width_px]`` for every x0 in ``starts``.

        Texton and HSV histograms take shared fast paths (:func:`texton_window_histograms`,
        :func:`hsv_window_histograms`); every other representation encodes the window
        crops as one batch.
        """
        t0 = time.perf_counter()
        if _is_textons(self.representation):
            X = texton_window_histograms(self.representation, image, starts, width_px)
        elif _is_hsv(self.representation) and image.ndim == 3:
            X = hsv_window_histograms(self.representation, image, starts, width_px)
        else:
            win = np.lib.stride_tricks.sliding_window_view(image, width_px, axis=1)  # (h, w-ww+1, [3,] ww)
            win = np.moveaxis(win, 1, 0)[starts]  # (n, h, [3,] ww)
            if image.ndim == 3:
                win = np.moveaxis(win, -1, 2)  # (n, h, ww, 3)
            X = self.representation.encode(np.ascontiguousarray(win))
        return self._score_vectors(X, t0)

    def _score_vectors(self, X: np.ndarray, t_encode_start: float) -> np.ndarray:
        """Score encoded vectors; book the encode time (since ``t_encode_start``) and the score time."""
        t1 = time.perf_counter()
        f = np.asarray(self.memory.score_samples(X), dtype=float)
        t2 = time.perf_counter()
        self.timings_s["encode"] += t1 - t_encode_start
        self.timings_s["score"] += t2 - t1
        self.calls += 1
        return f

    def reset_timings(self) -> None:
        self.timings_s = {"encode": 0.0, "score": 0.0}
        self.calls = 0


def _is_textons(rep) -> bool:
    try:
        from famcli.features.textons import TextonHistogram
    except ImportError:  # pragma: no cover - the features package is part of famcli
        return False
    return isinstance(rep, TextonHistogram)


def _is_hsv(rep) -> bool:
    try:
        from famcli.features.hsv import HsvHistogram
    except ImportError:  # pragma: no cover
        return False
    return isinstance(rep, HsvHistogram)


def _window_sums(per_column: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """Sums over columns [x0, x0 + width) of per-column rows (w, k), for every x0: (n, k)."""
    cum = np.concatenate([np.zeros((1,) + per_column.shape[1:], per_column.dtype), np.cumsum(per_column, axis=0)])
    return cum[starts + width] - cum[starts]


def hsv_window_histograms(rep, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
    """HSV histograms (n, 2B) float32 of the windows ``image[:, x0:x0 + width_px]``, from one conversion.

    The image is converted to HSV once; each selected pixel (S ≥ the threshold)
    is counted in its column's hue and value bins (the rules of
    :class:`famcli.features.hsv.HsvHistogram`), and a window's histogram is a
    difference of column cumulative sums: equal to ``rep.encode`` of the crops.
    """
    import cv2

    from famcli.features.hsv import saturation_threshold_u8

    b = rep.bins
    hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV_FULL)
    h, w = hsv.shape[:2]
    sel = hsv[..., 1] >= saturation_threshold_u8(rep.min_saturation)
    cols = np.broadcast_to(np.arange(w), (h, w))[sel]
    hue_bin = (hsv[..., 0][sel].astype(np.int64) * b) >> 8  # floor(H · B / 256)
    val_bin = (hsv[..., 2][sel].astype(np.int64) * b) >> 8
    per_col = np.zeros((w, 2 * b), dtype=np.int64)
    per_col += np.bincount(cols * (2 * b) + hue_bin, minlength=w * 2 * b).reshape(w, 2 * b)
    per_col += np.bincount(cols * (2 * b) + b + val_bin, minlength=w * 2 * b).reshape(w, 2 * b)
    counts = _window_sums(per_col, np.asarray(starts, dtype=np.int64), width_px)
    n_sel = counts[:, :b].sum(axis=1, keepdims=True)
    out = np.zeros(counts.shape, dtype=np.float32)
    np.divide(counts, n_sel, out=out, where=n_sel > 0, casting="unsafe")
    return out


def texton_window_histograms(rep, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
    """Texton histograms (n, K) float32 of the windows ``image[:, x0:x0 + width_px]``, sharing patch labels.

    Every p × p patch of the image is labelled once (``rep.labels``); a window
    holds the patches whose corner column lies in ``[x0, x0 + width_px − p]``.
    With all patches (``patches_per_image`` None or at least the patches of a
    window) the counts come from column cumulative sums and equal
    ``rep.encode`` of the window crops. With fewer, one random pattern of
    ``patches_per_image`` positions (without replacement, seeded by the
    representation's seed and the image's content, so runs repeat) is laid
    over every window: each window's histogram is then a uniform random
    subsample of its own patches, as ``rep.encode`` draws one.
    """
    labels = rep.labels(image)  # (hp, wp) int
    p = rep.dictionary.patch_size
    K = rep.n_textons
    hp, wp = labels.shape
    wwp = width_px - p + 1
    if wwp < 1:
        raise ValueError(f"a window {width_px} px wide is narrower than a {p}x{p} patch")
    starts = np.asarray(starts, dtype=np.int64)
    n = rep.patches_per_image
    if n is None or n >= hp * wwp:
        # Per-column one-hot counts, cumulated over columns: window counts by one subtraction.
        cols = np.broadcast_to(np.arange(1, wp + 1), (hp, wp))
        col_counts = np.bincount((cols * K + labels).ravel(), minlength=(wp + 1) * K).reshape(wp + 1, K)
        cum = np.cumsum(col_counts, axis=0)
        counts = cum[starts + wwp] - cum[starts]
        return (counts / float(hp * wwp)).astype(np.float32)
    seed = int(np.asarray(image, dtype=np.uint64).sum() % (2 ** 32))
    rng = np.random.default_rng([int(rep.random_state), seed])
    flat = rng.choice(hp * wwp, size=int(n), replace=False)
    r, c = np.divmod(flat, wwp)
    # One flat gather: the sample pattern (n,) shifted to every window's first column.
    idx = (r * wp + c)[None, :] + starts[:, None]  # (n_windows, n)
    lab = np.take(labels.ravel(), idx)
    lab += (np.arange(len(starts)) * K)[:, None]
    counts = np.bincount(lab.ravel(), minlength=len(starts) * K).reshape(len(starts), K)
    return (counts / float(n)).astype(np.float32)


@dataclass
class Decision:
    """A strategy's answer: turn by ``yaw_deg`` (counter-clockwise positive)."""

    yaw_deg: float
    familiarity: float
    candidates_yaw_deg: np.ndarray = field(repr=False)
    candidates_familiarity: np.ndarray = field(repr=False)


def _best(yaw_deg: np.ndarray, familiarity: np.ndarray) -> int:
    # Highest familiarity; among equals the smallest turn (then the leftmost, for determinism).
    order = np.lexsort((yaw_deg, np.abs(yaw_deg), -familiarity))
    return int(order[0])


Look = Callable[[Sequence[float]], np.ndarray]  # heading offsets (deg) -> views (n, h, w, 3)


class WindowStrategy:
    """The thesis's strategy: the best-matching window of the forward image sets the heading.

    Parameters
    ----------
    crop : str or (float, float)
        The stored part of a training view (see :func:`crop_bounds_px`); windows
        have its width.
    step_px : int
        Columns between neighbouring windows (1 = every position, the finest
        steering resolution: about ``hfov / width`` degrees).
    """

    name = "window"

    def __init__(self, crop: Crop = "centre-third", step_px: int = 1):
        if step_px < 1:
            raise ValueError(f"window step must be at least 1 pixel, got {step_px}")
        self.crop = crop
        self.step_px = int(step_px)

    def windows(self, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """Left columns of the windows and their yaw offsets in degrees.

        Windows sit at ``x0_stored + k·step_px`` for every integer k that keeps
        them inside the image.
        """
        x0, x1 = crop_bounds_px(camera.width, self.crop)
        ww = x1 - x0
        k_lo = -(x0 // self.step_px)
        k_hi = (camera.width - ww - x0) // self.step_px
        starts = x0 + self.step_px * np.arange(k_lo, k_hi + 1)
        centre_stored = x0 + (ww - 1) / 2.0
        yaw_deg = camera.column_to_yaw_deg(starts + (ww - 1) / 2.0) - camera.column_to_yaw_deg(centre_stored)
        return starts, np.asarray(yaw_deg, dtype=float)

    def decide_image(self, image: np.ndarray, camera: Camera, model: FamiliarityModel) -> Decision:
        """Decide from one forward image (h, w[, 3])."""
        starts, yaw_deg = self.windows(camera)
        x0, x1 = crop_bounds_px(camera.width, self.crop)
        f = model.score_windows(np.asarray(image), starts, x1 - x0)
        i = _best(yaw_deg, f)
        return Decision(float(yaw_deg[i]), float(f[i]), yaw_deg, f)

    def decide(self, look: Look, camera: Camera, model: FamiliarityModel) -> Decision:
        return self.decide_image(look([0.0])[0], camera, model)

    def get_params(self) -> dict:
        return {"name": self.name, "crop": self.crop, "step_px": self.step_px}


class ScanStrategy:
    """Baddeley's strategy: render a fan of headings, the most familiar one wins.

    Parameters
    ----------
    width_deg : float
        Total width of the fan (offsets within ±width/2).
    step_deg : float
        Spacing of the fan's headings.
    crop : str or (float, float)
        The stored part of each view that is scored.
    """

    name = "scan"

    def __init__(self, width_deg: float = 90.0, step_deg: float = 5.0, crop: Crop = "centre-third"):
        if step_deg <= 0 or width_deg < 0:
            raise ValueError(f"scan width must be >= 0 and step > 0 degrees, got {width_deg}, {step_deg}")
        self.width_deg = float(width_deg)
        self.step_deg = float(step_deg)
        self.crop = crop

    def offsets_deg(self) -> np.ndarray:
        k = int(np.floor(self.width_deg / 2.0 / self.step_deg + 1e-9))
        return self.step_deg * np.arange(-k, k + 1, dtype=float)

    def decide(self, look: Look, camera: Camera, model: FamiliarityModel) -> Decision:
        offsets = self.offsets_deg()
        f = model.score(stored_part(look(offsets), self.crop))
        i = _best(offsets, f)
        return Decision(float(offsets[i]), float(f[i]), offsets, f)

    def get_params(self) -> dict:
        return {"name": self.name, "width_deg": self.width_deg, "step_deg": self.step_deg, "crop": self.crop}


def make_strategy(name: str, crop: Crop = "centre-third", window_step_px: int = 1,
                  scan_width_deg: float = 90.0, scan_step_deg: float = 5.0):
    """Build ``window`` or ``scan`` by name."""
    if name == "window":
        return WindowStrategy(crop=crop, step_px=window_step_px)
    if name == "scan":
        return ScanStrategy(width_deg=scan_width_deg, step_deg=scan_step_deg, crop=crop)
    raise ValueError(f"unknown strategy {name!r} (known: window, scan)")
