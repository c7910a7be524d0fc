"""One familiarity curve over headings: its metrics and its smoothing (thesis §IV-A, Fig. 10).

A *familiarity curve* ``F`` holds the familiarity of views taken at headings on a regular circular
grid (``F[k]`` at ``k * step_deg``) against one trained view; every function here treats it as
circular (index ``n`` is index ``0`` again) unless it says otherwise. :mod:`famcli.analysis.rotation`
builds the curves of a dataset and applies these to them; the definitions are in its docstring.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np

from famcli.infra.errors import ParameterError

__all__ = [
    "BoA",
    "climb_to_maximum",
    "check_tie_tolerance",
    "basin_of_attraction",
    "peak_ratio",
    "circular_correlation",
    "moving_average_size",
    "moving_average_weights",
    "circular_moving_average",
    "matlab_smooth",
    "check_smoothing_span",
    "smooth_curves",
    "SMOOTHING_METHODS",
    "SPAN_UNITS",
]


@dataclass(frozen=True)
class BoA:
    """A basin of attraction on a circular curve of ``n`` samples.

    Attributes
    ----------
    fraction : float
        Width of the basin / 360°, in [0, 1]; 1.0 when the descent met itself.
    left_index, right_index : int
        Indices (0..n-1) of the minima that bound the basin: walking from
        ``peak_index`` towards smaller indices ends at ``left_index``, towards
        larger indices at ``right_index`` (both wrap).
    peak_index : int
        The local maximum reached by climbing from the trained index.
    """

    fraction: float
    left_index: int
    right_index: int
    peak_index: int

    @property
    def percent(self) -> float:
        return 100.0 * self.fraction


def _as_curve(familiarity: np.ndarray) -> np.ndarray:
    f = np.asarray(familiarity, dtype=float)
    if f.ndim != 1 or f.size < 2:
        raise ParameterError("familiarity", f"a familiarity curve is a 1-D array of at least 2 samples, "
                                            f"got shape {f.shape}")
    if not np.all(np.isfinite(f)):
        raise ParameterError("familiarity", "a familiarity curve must be finite (bin the headings first; "
                                            "gaps are not allowed)")
    return f


def _first_different(f: np.ndarray, i: int, direction: int) -> tuple[int, float]:
    """Steps to, and value of, the first sample from ``i`` along ``direction`` that differs from ``f[i]``."""
    n = f.size
    for k in range(1, n):
        v = f[(i + direction * k) % n]
        if v != f[i]:
            return k, v
    return n, f[i]


def climb_to_maximum(familiarity: np.ndarray, start_index: int) -> int:
    """Hill-climb on a circular curve from ``start_index`` to a local maximum.

    At each step the climber looks both ways; across a plateau (equal values) it
    looks on to the first different value. It moves to the side whose first
    different value is higher than the current one, the higher of the two when
    both are (ties between the two sides go towards larger indices, i.e. larger
    headings), and stops when neither side rises. On a plateau that is a local
    maximum it stops at the plateau sample it reached first.

    Parameters
    ----------
    familiarity : array (n,)
    start_index : int

    Returns
    -------
    int
        Index of the local maximum.
    """
    f = _as_curve(familiarity)
    n = f.size
    i = int(start_index) % n
    while True:
        k_up, v_up = _first_different(f, i, +1)
        k_dn, v_dn = _first_different(f, i, -1)
        best = None
        if v_up > f[i] and (v_up >= v_dn):
            best = (i + k_up) % n
        elif v_dn > f[i]:
            best = (i - k_dn) % n
        if best is None:
            return i
        i = best  # values strictly increase, so this terminates


def _descend(f: np.ndarray, peak: int, direction: int, tolerance: float = 0.0) -> int:
    """Steps from ``peak`` along ``direction`` to the bound of the basin on that side.

    The walk goes on while the next sample is at most ``tolerance`` above the lowest
    value reached so far on this side; the bound is the last sample at that lowest
    value. With ``tolerance`` 0 this is "walk until the next sample rises strictly".
    """
    n = f.size
    steps = low_steps = 0
    low = f[peak]
    while steps < n:
        nxt = f[(peak + direction * (steps + 1)) % n]
        if nxt - low > tolerance:
            break
        steps += 1
        if nxt <= low:
            low, low_steps = nxt, steps
    return low_steps


def check_tie_tolerance(tie_tolerance: float) -> float:
    """``tie_tolerance`` as a float; :class:`ParameterError` unless finite and ≥ 0."""
    t = float(tie_tolerance)
    if not (math.isfinite(t) and t >= 0):
        raise ParameterError("tie_tolerance", f"a tie tolerance is a finite fraction ≥ 0 of the curve's range, got {t:g}")
    return t


def basin_of_attraction(familiarity: np.ndarray, trained_index: int, tie_tolerance: float = 0.0) -> BoA:
    """Basin of attraction of a circular familiarity curve (thesis §IV-A, Fig. 6).

    From ``trained_index`` climb to the local maximum (:func:`climb_to_maximum`),
    then walk down both sides until the curve first rises strictly; equal
    neighbours do not stop the walk (ties continue), so a flat floor belongs to
    the basin up to where the curve rises again. The basin is the angular width
    between the two minima reached, divided by 360°. When the two walks together
    cover the whole circle (a curve that falls all the way round meets itself, a
    constant curve included) the basin is 100 %.

    ``tie_tolerance`` ``T`` lets a near-tie not end a basin: with
    ``tol = T · (max F − min F)``, the walk down one side goes on while the next
    sample is at most ``tol`` above the lowest value reached so far on that side,
    and the bound is the last sample at that lowest value. ``T = 0`` (the thesis)
    is the rule above. The climb to the maximum is not affected.

    Parameters
    ----------
    familiarity : array (n,)
        Familiarity at ``n`` headings equally spaced over 360° (higher = more familiar).
    trained_index : int
        Index of the trained heading.
    tie_tolerance : float
        ``T`` ≥ 0, a fraction of the curve's range (default 0).

    Returns
    -------
    BoA
        ``fraction`` = (steps left + steps right) / n, capped at 1.

    Examples
    --------
    Twelve headings 30° apart, the trained view at index 6 (180°): the curve falls to minima at
    indices 3 and 9 and rises beyond them, so the basin spans 6 of 12 steps, 180° of 360°:

    >>> import numpy as np
    >>> f = np.array([-1, -2, -3, -4, -2, -1, 0, -1, -2, -4, -3, -2], dtype=float)
    >>> b = basin_of_attraction(f, trained_index=6)
    >>> b.percent, b.left_index, b.right_index, b.peak_index
    (50.0, 3, 9, 6)
    """
    f = _as_curve(familiarity)
    n = f.size
    tol = check_tie_tolerance(tie_tolerance) * float(f.max() - f.min())
    peak = climb_to_maximum(f, trained_index)
    right = _descend(f, peak, +1, tol)
    left = _descend(f, peak, -1, tol)
    if right + left >= n:
        return BoA(1.0, (peak - left) % n if left < n else peak, (peak + right) % n if right < n else peak, peak)
    return BoA((right + left) / n, (peak - left) % n, (peak + right) % n, peak)


def peak_ratio(familiarity: np.ndarray) -> float:
    """Peak ratio (thesis eq. 5): ``(max F − mean F) / (max F − min F)``.

    A constant curve has no peak: NaN. The ratio does not change when the curve is
    shifted or scaled by a positive factor. Accepts (..., n) arrays (one ratio per curve).

    Examples
    --------
    >>> peak_ratio([0.0, 1.0, 2.0, 3.0])   # (3 − 1.5) / (3 − 0)
    0.5
    >>> peak_ratio([[0.0, 1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 4.0]])
    array([0.5 , 0.75])
    """
    f = np.asarray(familiarity, dtype=float)
    fmax, fmin, fmean = f.max(axis=-1), f.min(axis=-1), f.mean(axis=-1)
    span = fmax - fmin
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(span > 0, (fmax - fmean) / np.where(span > 0, span, 1.0), np.nan)
    return float(out) if out.ndim == 0 else out


def circular_correlation(familiarity: np.ndarray) -> float:
    """Pearson's r between neighbouring headings, circularly: ``corr(F[i], F[(i+1) mod n])``.

    NaN for a constant curve. Accepts (..., n) arrays (one coefficient per curve).
    """
    f = np.asarray(familiarity, dtype=float)
    g = np.roll(f, -1, axis=-1)
    a = f - f.mean(axis=-1, keepdims=True)
    b = g - g.mean(axis=-1, keepdims=True)
    num = (a * b).sum(axis=-1)
    den = np.sqrt((a * a).sum(axis=-1) * (b * b).sum(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)
    return float(out) if out.ndim == 0 else out


def _window_samples(span_deg: float, step_deg: float) -> float:
    """``w = round(span_deg / step_deg)`` of :func:`moving_average_weights`, or ``inf`` when no int is that large."""
    if not (math.isfinite(step_deg) and step_deg > 0):
        raise ParameterError("step_deg", f"a heading step must be a positive number of degrees, got {step_deg:g}°")
    if not math.isfinite(span_deg):
        raise ParameterError("span_deg", f"{span_deg} is not a finite number of degrees")
    if span_deg < 0:
        raise ParameterError("span_deg", f"a smoothing span must not be negative, got {span_deg:g}°")
    ratio = span_deg / step_deg
    return float(round(ratio)) if ratio < 2.0**53 else math.inf  # round(inf) would raise


def moving_average_size(span_deg: float, step_deg: float) -> float:
    """The number of weights :func:`moving_average_weights` gives, worked out without making them.

    A float: a tiny ``step_deg`` under a large span asks for astronomically many (``inf`` beyond float),
    which a caller compares with the samples it has before anything is allocated.
    """
    w = _window_samples(span_deg, step_deg)
    return 1.0 if w <= 1 else w if w % 2 else w + 1


def _wider_than_the_turn(span_deg: float, n_samples: int, step_deg: float) -> str:
    # past a trillion headings the digits say nothing (a step of 1e-300° makes 303 of them)
    count = f"{n_samples}" if n_samples < 10**12 else f"{float(n_samples):.3g}"
    return f"a span of {span_deg:g}° is wider than the full turn ({count} headings of {step_deg:g}°)"


def moving_average_weights(span_deg: float, step_deg: float, n_samples: int | None = None) -> np.ndarray:
    """Weights of the centred moving average of ``span_deg`` on a grid of ``step_deg``.

    The window holds ``w = round(span_deg / step_deg)`` samples. An odd ``w`` is a
    plain centred window of ``w`` equal weights. An even ``w`` cannot be centred on
    a sample, so it becomes the centred "2×w" average of statistics: ``w + 1``
    samples, the two end ones at half weight (total weight still ``w``), which keeps
    the span and introduces no half-step shift. ``w <= 1`` is no smoothing.
    (MATLAB's ``smooth`` instead reduces an even span by one sample.)

    A window wider than ``n_samples`` (the curve's full turn) is refused, and so is one
    that would not fit in memory, before its weights are made (:func:`moving_average_size`).
    """
    size = moving_average_size(span_deg, step_deg)
    if n_samples is not None:
        if size > n_samples:
            raise ParameterError("span_deg", _wider_than_the_turn(span_deg, n_samples, step_deg))
    elif size > 1 << 20:  # no curve bounds the window: one that cannot fit in memory is refused, not attempted
        from famcli.infra.limits import check_memory

        check_memory(8.0 * size, f"a smoothing window of {size:.4g} weights (span {span_deg:g}° over steps of "
                                 f"{step_deg:g}°)", param="span_deg",
                     advice="choose a larger heading step or a smaller span")
    w = int(_window_samples(span_deg, step_deg))
    if w <= 1:
        return np.ones(1)
    if w % 2:
        return np.full(w, 1.0 / w)
    weights = np.ones(w + 1)
    weights[0] = weights[-1] = 0.5
    return weights / w


def circular_moving_average(familiarity: np.ndarray, span_deg: float, step_deg: float) -> np.ndarray:
    """Moving average on a circle, span in degrees (see :func:`moving_average_weights`).

    Parameters
    ----------
    familiarity : array (..., n)
        Curves on a regular heading grid of ``step_deg`` covering 360°; the last
        axis wraps.
    span_deg, step_deg : float

    Returns
    -------
    array (..., n)
        The smoothed curves (same shape).
    """
    f = np.asarray(familiarity, dtype=float)
    n = f.shape[-1]
    weights = moving_average_weights(span_deg, step_deg, n_samples=n)
    half = weights.size // 2
    out = np.zeros_like(f)
    for k, w in enumerate(weights):  # loop over the few window taps, vectorised over curves and headings
        out += w * np.roll(f, half - k, axis=-1)
    return out


#: Smoothing readings and the unit each counts its span in.
SMOOTHING_METHODS = ("circular", "matlab")
SPAN_UNITS = {"circular": "deg", "matlab": "samples"}


def matlab_smooth(y: np.ndarray, span_samples: int) -> np.ndarray:
    """MATLAB's ``smooth(y, span)`` (moving average) along the last axis, not circular.

    As MathWorks documents it: a span larger than ``n = len(y)`` is reduced to
    ``n``; an even span is reduced by 1; each output is the mean of the ``span``
    samples centred on it, and near the two ends the window shrinks symmetrically
    to the samples that exist, so ``yy[0] = y[0]``,
    ``yy[1] = (y[0] + y[1] + y[2]) / 3``, … and ``yy[-1] = y[-1]``. A span of 0 or
    1 (or 2) leaves ``y`` as it is (famcli's "no smoothing" is span 0).

    Parameters
    ----------
    y : array (..., n)
        Samples; the last axis is smoothed (its two ends are ends, it does not wrap).
    span_samples : int
        Window length in samples, a whole number ≥ 0.

    Returns
    -------
    array (..., n)
        The smoothed samples (float).

    Examples
    --------
    >>> matlab_smooth([3, 8, 2, 1, 5, 5], 5).round(4).tolist()
    [3.0, 4.3333, 3.8, 4.2, 3.6667, 5.0]
    """
    f = np.asarray(y, dtype=float)
    span = float(span_samples)
    if not (math.isfinite(span) and span >= 0 and span == int(span)):
        raise ParameterError("span_samples", f"a MATLAB smoothing span is a whole number of samples ≥ 0, "
                                             f"got {span_samples!r}")
    n = f.shape[-1]
    width = min(int(span), n)
    width -= 1 - width % 2  # an even span loses one sample
    if width <= 1:
        return f.copy()
    i = np.arange(n)
    half = np.minimum((width - 1) // 2, np.minimum(i, n - 1 - i))
    csum = np.concatenate([np.zeros(f.shape[:-1] + (1,)), np.cumsum(f, axis=-1)], axis=-1)
    return (csum[..., i + half + 1] - csum[..., i - half]) / (2 * half + 1)


def check_smoothing_span(span: float, n_samples: int, step_deg: float, method: str = "circular") -> None:
    """:class:`ParameterError` unless ``span`` can smooth a curve of ``n_samples`` under ``method``.

    ``"circular"``: degrees ≥ 0 whose window fits in the full turn; ``"matlab"``:
    a whole number of samples ≥ 0 (a span ≥ n is MATLAB's documented reduction to n).
    """
    if method not in SMOOTHING_METHODS:
        raise ParameterError("method", f"smoothing method {method!r} is not one of {', '.join(SMOOTHING_METHODS)}")
    s = float(span)
    if method == "matlab":
        if not (math.isfinite(s) and s >= 0 and s == int(s)):
            raise ParameterError("span_samples", f"a MATLAB smoothing span is a whole number of samples ≥ 0, got {s:g}")
        return
    if not math.isfinite(s):
        raise ParameterError("span_deg", f"{s} is not a finite number of degrees")
    if moving_average_size(s, step_deg) > n_samples:  # compared before any weight is made
        raise ParameterError("span_deg", _wider_than_the_turn(s, n_samples, step_deg))


def smooth_curves(familiarity: np.ndarray, span: float, step_deg: float, method: str = "circular") -> np.ndarray:
    """Smooth curves (..., n) under one reading; ``span`` is in :data:`SPAN_UNITS` ``[method]``.

    ``"circular"``: :func:`circular_moving_average` (span in degrees, wraps);
    ``"matlab"``: :func:`matlab_smooth` (span in samples, the 0…360° array's ends are ends).
    """
    check_smoothing_span(span, np.shape(familiarity)[-1], step_deg, method)
    if method == "matlab":
        return matlab_smooth(familiarity, int(span))
    return circular_moving_average(familiarity, span, step_deg)
