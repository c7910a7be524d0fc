"""The one rule for which columns a crop keeps (every command, every analysis and homing use it).

A crop is a pair of width fractions ``(x0, x1)``, 0 ≤ x0 < x1 ≤ 1, or None (the
whole image). ``"centre-third"`` is (1/3, 2/3): the part of each 90° view the
thesis stores while learning a route (§VII).

The rule (:func:`bounds`): each edge goes to the nearest column boundary,
measured from its own side of the image, and an exact half rounds outwards
(towards that side, keeping the column)::

    c0 = ⌈x0·w − ½⌉            (left edge: from the left border)
    c1 = w − ⌈(1 − x1)·w − ½⌉   (right edge: from the right border)

Measuring each edge from its own border makes a mirror-symmetric crop keep
mirror-symmetric columns at every width: the centre third's centre is the
image centre (no steering bias in homing), e.g. 22 of 64 columns with 21 on
either side, 2 of 6, 1 of 3. Fractions are taken as exact rationals (the
nearest with a denominator up to 10⁶), so ``0.25`` of a 10-pixel image is an
exact half and 1/3 given as a float is a third. A crop that keeps no column
(the centre third of a 2-pixel image) is a :class:`~famcli.infra.errors.ParameterError`.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction
from typing import Union

import numpy as np

from famcli.infra.errors import ParameterError

__all__ = ["Crop", "CENTRE_THIRD", "parse", "bounds", "apply", "describe"]

#: A crop: width fractions (x0, x1), or None for the whole image.
Crop = Union[tuple[float, float], None]
#: The thesis's stored part of a route view.
CENTRE_THIRD: tuple[float, float] = (1.0 / 3.0, 2.0 / 3.0)
_CENTRE_THIRD_NAMES = ("centre-third", "center-third")
_FULL_NAMES = ("", "none", "full")
_MAX_DENOMINATOR = 1_000_000


def parse(crop, param: str = "crop") -> Crop:
    """A crop as fractions ``(x0, x1)`` of the width, or None for no crop.

    Parameters
    ----------
    crop : None, str or pair of numbers
        None, ``"full"``/``"none"``, ``"centre-third"``, ``"X0,X1"`` or ``(x0, x1)``.
    param : str
        The parameter name errors report.

    Raises
    ------
    ParameterError
        Not one of those forms, or fractions outside 0 ≤ x0 < x1 ≤ 1.
    """
    if crop is None:
        return None
    if isinstance(crop, str):
        text = crop.strip().lower()
        if text in _FULL_NAMES:
            return None
        if text in _CENTRE_THIRD_NAMES:
            return CENTRE_THIRD
        parts = text.split(",")
    else:
        parts = list(crop) if isinstance(crop, (tuple, list, np.ndarray)) else [crop]
    try:
        if len(parts) != 2:
            raise ValueError
        x0, x1 = (float(v) for v in parts)
    except (TypeError, ValueError):
        raise ParameterError(param, f"{param} {crop!r} is not 'centre-third', 'full' or two width fractions "
                                    "X0,X1 (e.g. 0.25,0.75)") from None
    if not (math.isfinite(x0) and math.isfinite(x1) and 0.0 <= x0 < x1 <= 1.0):
        raise ParameterError(param, f"{param} fractions must satisfy 0 <= x0 < x1 <= 1, got {x0:g},{x1:g}")
    return (x0, x1)


def _exact(x: float) -> Fraction:
    return Fraction(x).limit_denominator(_MAX_DENOMINATOR)


def _ceil_minus_half(a: Fraction) -> int:
    """⌈a − ½⌉ in exact arithmetic."""
    return math.ceil(a - Fraction(1, 2))


@functools.lru_cache(maxsize=256)
def _columns(w: int, x0: float, x1: float) -> tuple[int, int]:
    # Cached: a homing step asks for the same few widths thousands of times, and Fraction arithmetic is slow.
    return _ceil_minus_half(_exact(x0) * w), w - _ceil_minus_half((1 - _exact(x1)) * w)


def bounds(width_px: int, crop, param: str = "crop") -> tuple[int, int]:
    """Columns ``[c0, c1)`` a crop keeps of an image ``width_px`` wide (see the module rule).

    Raises
    ------
    ParameterError
        The crop is malformed, or keeps no column of this width.
    """
    fr = parse(crop, param)
    w = int(width_px)
    if fr is None:
        return 0, w
    c0, c1 = _columns(w, fr[0], fr[1])
    if c1 <= c0:
        raise ParameterError(param, f"{param} {describe(fr)} of an image {w} pixels wide keeps no column")
    return c0, c1


def apply(images: np.ndarray, crop, param: str = "crop") -> np.ndarray:
    """Keep the crop's columns of a batch (n, h, w[, 3]) — a view, no copy."""
    arr = np.asarray(images)
    if crop is None:
        return arr
    c0, c1 = bounds(arr.shape[2], crop, param)
    return arr[:, :, c0:c1]


def describe(crop) -> str:
    """``centre-third``, ``full`` or ``X0,X1`` — the text :func:`parse` reads back."""
    fr = parse(crop)
    if fr is None:
        return "full"
    if fr == CENTRE_THIRD:
        return "centre-third"
    return f"{fr[0]:g},{fr[1]:g}"
