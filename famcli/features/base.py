"""The Representation interface and its registry (docs/architecture.md §4).

A Representation turns a batch of images (n, h, w[, 3]) uint8 RGB into vectors
(n, d) float32. Its parameters (``get_params()``) are recorded wherever its
vectors are stored, so that a memory can refuse views encoded differently.

Every representation declares the same interface: ``encode(images,
first_index=0)`` (``first_index`` numbers the batch's first image for a
representation that seeds a per-image subsample by position; the built-in ones
ignore it — sampled textons seed theirs by the image's bytes) and
``encode_windows(image, starts, width_px)`` (the vectors of many column windows
of one image; representations with a shared-work fast path override it).
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

from famcli.infra.errors import InputError, ParameterError

__all__ = [
    "Representation", "register", "REGISTRY", "make_representation", "representation_names", "as_batch",
    "representation_from_params", "window_batch", "NORMALISATIONS", "check_normalise", "zscore_rows", "clahe_batch",
]

REGISTRY: dict[str, type["Representation"]] = {}


def register(cls: type["Representation"]) -> type["Representation"]:
    """Class decorator: make a representation available by its ``name``."""
    REGISTRY[cls.name] = cls
    return cls


def as_batch(images) -> np.ndarray:
    """Images as one uint8 array (n, h, w[, 3]). A 2-D array is one greyscale image.

    A 3-D array is taken as a batch of greyscale images when its last axis is not
    3, else as a batch of colour images only if it has 4 dimensions; pass single
    colour images through :meth:`Representation.encode_one`.
    """
    arr = np.asarray(images)
    if arr.dtype == object:
        raise ParameterError("images", "images in a batch must share one size")
    if arr.ndim == 2:
        arr = arr[None]
    return arr


def check_uint8(arr: np.ndarray) -> np.ndarray:
    """``arr`` unchanged if it is uint8, else a :class:`ParameterError` naming ``images``."""
    if arr.dtype != np.uint8:
        raise ParameterError("images", f"images must be uint8, got {arr.dtype}")
    return arr


def window_batch(image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
    """The windows ``image[:, x0:x0 + width_px]`` for every x0 in ``starts`` as one batch (n, h, width_px[, 3])."""
    win = np.lib.stride_tricks.sliding_window_view(image, width_px, axis=1)  # (h, w-ww+1, [3,] ww)
    win = np.moveaxis(win, 1, 0)[np.asarray(starts, dtype=np.int64)]  # (n, h, [3,] ww)
    if image.ndim == 3:
        win = np.moveaxis(win, -1, 2)  # (n, h, ww, 3)
    return np.ascontiguousarray(win)


#: Per-image normalisations of the raw and edges vectors: ``none`` (as encoded), ``zscore``; and, for raw
#: pixels only, ``clahe`` (:func:`clahe_batch`, the contrast enhancement of SeqSLAM's C++ front ends).
NORMALISATIONS = ("none", "zscore", "clahe")
#: CLAHE's clip limit and tile grid (OpenCV's usual 2.0 and 8×8 tiles).
CLAHE_CLIP_LIMIT = 2.0
CLAHE_TILES = (8, 8)


def check_normalise(normalise) -> str:
    """``normalise`` as one of :data:`NORMALISATIONS` (None is ``none``), else a :class:`ParameterError`."""
    value = "none" if normalise is None else normalise
    if value not in NORMALISATIONS:
        raise ParameterError("normalise", f"normalise must be one of {', '.join(NORMALISATIONS)}, got {normalise!r}")
    return value


def clahe_batch(images: np.ndarray) -> np.ndarray:
    """Contrast-limited adaptive histogram equalisation of each 8-bit greyscale image (OpenCV's CLAHE).

    Parameters
    ----------
    images : array (n, h, w) uint8
        Greyscale images, e.g. frames after the resize of the raw representation.

    Returns
    -------
    array (n, h, w) uint8
        Each image equalised over :data:`CLAHE_TILES` tiles with the clip limit :data:`CLAHE_CLIP_LIMIT`
        (bilinear between tiles): a local contrast that does not depend on the scene's brightness.
    """
    import cv2

    clahe = cv2.createCLAHE(clipLimit=CLAHE_CLIP_LIMIT, tileGridSize=CLAHE_TILES)
    out = np.empty_like(images)
    for k, image in enumerate(images):
        out[k] = clahe.apply(np.ascontiguousarray(image))
    return out


def zscore_rows(vectors: np.ndarray) -> np.ndarray:
    """Each row minus its mean, divided by its standard deviation (population, ddof 0), in place.

    Parameters
    ----------
    vectors : array (n, d) float32
        One vector per image (its pixels after resize and crop).

    Returns
    -------
    array (n, d) float32
        ``(v - mean(v)) / sd(v)`` per row: mean 0, s.d. 1, and exactly the same for
        ``a·v + b`` (a > 0). A constant row (s.d. 0) has nothing to scale: it
        becomes all zeros (mean removed), never NaN.
    """
    rows = np.asarray(vectors, dtype=np.float64)
    centred = rows - rows.mean(axis=1, keepdims=True)
    sd = np.sqrt((centred * centred).mean(axis=1, keepdims=True))
    # A constant image's centred row is exactly 0; dividing it by 1 keeps it 0.
    centred /= np.where(sd > 0, sd, 1.0)
    vectors[...] = centred
    return vectors


class Representation(abc.ABC):
    """An image representation: ``encode(images) -> (n, d) float32``."""

    name: ClassVar[str] = ""

    @abc.abstractmethod
    def encode(self, images: np.ndarray, first_index: int = 0) -> np.ndarray:
        """Encode a batch of images (n, h, w[, 3]) uint8 into vectors (n, d) float32.

        ``first_index`` numbers the first image of the batch (for seeds of per-image
        subsamples by position); representations without such seeds ignore it.
        """

    @abc.abstractmethod
    def get_params(self) -> dict[str, Any]:
        """JSON-serialisable parameters that determine the vectors (include the name)."""

    @classmethod
    def from_params(cls, params: dict[str, Any], dictionary=None) -> "Representation":
        """Rebuild from recorded ``get_params()`` (``dictionary``: only textons use it)."""
        return cls(**{k: v for k, v in params.items() if k != "name"})

    def encode_one(self, image: np.ndarray) -> np.ndarray:
        """Encode a single image (h, w[, 3]) into a vector (d,)."""
        return self.encode(np.asarray(image)[None])[0]

    def encode_windows(self, image: np.ndarray, starts: np.ndarray, width_px: int) -> np.ndarray:
        """Vectors (n, d) of the windows ``image[:, x0:x0 + width_px]`` for every x0 in ``starts``.

        Equal to ``encode`` of the window crops; this default encodes them as one batch.
        """
        return self.encode(window_batch(np.asarray(image), starts, width_px))

    def describe(self) -> str:
        """A short human-readable label, e.g. ``raw 64x36``."""
        return self.name


def _load_registry() -> None:
    """The built-ins (importing famcli.features registers them) and the plugins of ``famcli.representations``."""
    from famcli import features  # noqa: F401
    from famcli.infra.plugins import REPRESENTATIONS, check_plugin_class, load_plugins

    load_plugins(REPRESENTATIONS, lambda name, obj: check_plugin_class(name, obj, Representation, "name", REGISTRY))


def representation_names() -> list[str]:
    _load_registry()
    return sorted(REGISTRY)


def _lookup(name: str) -> type[Representation]:
    _load_registry()
    if name not in REGISTRY:
        raise ParameterError("representation",
                             f"unknown representation {name!r} (known: {', '.join(sorted(REGISTRY))})")
    return REGISTRY[name]


def make_representation(name: str, **params: Any) -> Representation:
    """Build a registered representation by name; unknown names list the known ones.

    Examples
    --------
    A white 8×4 image, resized (INTER_AREA) to 2×1 pixels and scaled to 0..1:

    >>> import numpy as np
    >>> rep = make_representation("raw", size=(2, 1))
    >>> rep.encode(np.full((1, 4, 8), 255, np.uint8))
    array([[1., 1.]], dtype=float32)
    >>> rep.get_params()
    {'name': 'raw', 'size': [2, 1]}
    """
    return _lookup(name)(**params)


def representation_from_params(params: dict[str, Any], dictionary=None) -> Representation:
    """Rebuild a representation from its recorded ``get_params()``.

    Parameters
    ----------
    params : dict
        As returned by ``Representation.get_params()`` (``name`` included).
    dictionary : TextonDictionary or path, optional
        Needed for ``textons``; its checksum must equal the recorded one.
    """
    if not isinstance(params, dict) or "name" not in params:
        raise InputError(f"recorded representation parameters lack a name: {params!r}")
    return _lookup(params["name"]).from_params(params, dictionary=dictionary)
