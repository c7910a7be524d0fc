"""The Representation interface and its registry (DESIGN §4).

A Representation turns a batch of images (n, h, w[, 3]) uint8 RGB into vectors
(n, d) float32. Its parameters (``get_params()``) are recorded wherever its
vectors are stored, so that a memory can refuse views encoded differently.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

__all__ = ["Representation", "register", "REGISTRY", "make_representation", "representation_names", "as_batch"]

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
        raise ValueError("images in a batch must share one size")
    if arr.ndim == 2:
        arr = arr[None]
    return arr


class Representation(abc.ABC):
    """An image representation: ``encode(images) -> (n, d) float32``."""

    name: ClassVar[str] = ""

    @abc.abstractmethod
    def encode(self, images: np.ndarray) -> np.ndarray:
        """Encode a batch of images (n, h, w[, 3]) uint8 into vectors (n, d) float32."""

    @abc.abstractmethod
    def get_params(self) -> dict[str, Any]:
        """JSON-serialisable parameters that determine the vectors (include the name)."""

    def encode_one(self, image: np.ndarray) -> np.ndarray:
        """Encode a single image (h, w[, 3]) into a vector (d,)."""
        return self.encode(np.asarray(image)[None])[0]

    def describe(self) -> str:
        """A short human-readable label, e.g. ``raw 64x36``."""
        return self.name


def representation_names() -> list[str]:
    from famcli import features  # noqa: F401  (importing registers the built-ins)

    return sorted(REGISTRY)


def make_representation(name: str, **params: Any) -> Representation:
    """Build a registered representation by name; unknown names list the known ones."""
    from famcli import features  # noqa: F401
    from famcli.errors import InputError

    if name not in REGISTRY:
        raise InputError(f"unknown representation {name!r} (known: {', '.join(sorted(REGISTRY))})")
    return REGISTRY[name](**params)
