"""Rotation on the spot: familiarity curves and their metrics (thesis §IV, Table III; docs/architecture.md §5).

A *familiarity curve* ``F`` holds the familiarity of views taken at headings on a
regular circular grid (``F[k]`` at ``k * step_deg``) against one trained view.
All metrics treat the curve as circular: index ``n`` is index ``0`` again.

Metrics (van Dalen 2016, §IV-A):

- basin of attraction (:func:`basin_of_attraction`): the angular width between the
  two local minima that enclose the maximum reached by climbing from the trained
  heading, divided by 360°;
- peak ratio (:func:`peak_ratio`, eq. 5): ``(max F − mean F) / (max F − min F)``;
- correlation coefficient (:func:`circular_correlation`): Pearson's r between
  ``F[i]`` and ``F[i+1]`` (wrapping);
- smoothing (:func:`smooth_curves`), BoA as a function of span (Fig. 10), under two
  readings: ``"circular"`` (:func:`circular_moving_average`, the curve wraps, span in
  degrees) and ``"matlab"`` (:func:`matlab_smooth`, MATLAB's ``smooth(y, span)`` on the
  0…355° array as it stands, span in samples). The thesis's Figs. 10–12 fit the MATLAB
  reading (docs/analyze-rotation.md).

:func:`rotation_curves` builds the curves of a dataset (per place, per
representation) and :func:`rotation_metrics` the per-place metrics and the
smoothing sweep.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from famcli.angles import angle_diff_deg, wrap_deg
from famcli.infra.errors import DatasetError, ParameterError

__all__ = [
    "BoA",
    "HeadingBins",
    "PlaceCurves",
    "RotationCurves",
    "RotationMetrics",
    "PLACE_COLUMNS",
    "basin_of_attraction",
    "peak_ratio",
    "circular_correlation",
    "circular_moving_average",
    "moving_average_weights",
    "matlab_smooth",
    "smooth_curves",
    "check_smoothing_span",
    "infer_step_deg",
    "check_turns",
    "check_tie_tolerance",
    "SMOOTHING_METHODS",
    "SPAN_UNITS",
    "bin_headings",
    "check_step_deg",
    "climb_to_maximum",
    "rotation_curves",
    "rotation_metrics",
    "score_against",
    "THESIS_TABLE_III",
]

#: The thesis's Cyberzoo results (Table III), for side-by-side reports.
THESIS_TABLE_III: dict[str, dict[str, float]] = {
    "raw": {"boa_mean_pct": 9.13, "boa_std_pct": 3.38, "peak_ratio_mean": 0.52, "peak_ratio_std": 0.054,
            "correlation_mean": 0.82, "correlation_std": 0.093, "local_optima": 1},
    "textons": {"boa_mean_pct": 12.7, "boa_std_pct": 6.57, "peak_ratio_mean": 0.41, "peak_ratio_std": 0.095,
                "correlation_mean": 0.92, "correlation_std": 0.025, "local_optima": 2},
    "hsv": {"boa_mean_pct": 11.7, "boa_std_pct": 4.24, "peak_ratio_mean": 0.37, "peak_ratio_std": 0.093,
            "correlation_mean": 0.84, "correlation_std": 0.14, "local_optima": 2},
}


# --------------------------------------------------------------------------- metrics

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


def moving_average_weights(span_deg: float, step_deg: float) -> np.ndarray:
    """Weights of the centred moving average of ``span_deg`` on a grid of ``step_deg``.

    The window holds ``w = round(span_deg / step_deg)`` samples. An odd ``w`` is a
    plain centred window of ``w`` equal weights. An even ``w`` cannot be centred on
    a sample, so it becomes the centred "2×w" average of statistics: ``w + 1``
    samples, the two end ones at half weight (total weight still ``w``), which keeps
    the span and introduces no half-step shift. ``w <= 1`` is no smoothing.
    (MATLAB's ``smooth`` instead reduces an even span by one sample.)
    """
    if span_deg < 0:
        raise ParameterError("span_deg", f"a smoothing span must not be negative, got {span_deg:g}°")
    w = int(round(span_deg / step_deg))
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
    weights = moving_average_weights(span_deg, step_deg)
    n = f.shape[-1]
    if weights.size > n:
        raise ParameterError("span_deg", f"smoothing span {span_deg:g}° is wider than the full turn "
                                         f"({n} samples of {step_deg:g}°)")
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
    if moving_average_weights(s, step_deg).size > n_samples:
        raise ParameterError("span_deg", f"a span of {s:g}° is wider than the full turn "
                                         f"({n_samples} headings of {step_deg:g}°)")


def smooth_curves(familiarity: np.ndarray, span: float, step_deg: float, method: str = "circular") -> np.ndarray:
    """Smooth curves (..., n) under one reading; ``span`` is in :data:`SPAN_UNITS` ``[method]``.

    ``"circular"``: :func:`circular_moving_average` (span in degrees, wraps);
    ``"matlab"``: :func:`matlab_smooth` (span in samples, the 0…360° array's ends are ends).
    """
    check_smoothing_span(span, np.shape(familiarity)[-1], step_deg, method)
    if method == "matlab":
        return matlab_smooth(familiarity, int(span))
    return circular_moving_average(familiarity, span, step_deg)


# --------------------------------------------------------------------------- heading bins

@dataclass(frozen=True)
class HeadingBins:
    """Frames assigned to a regular heading grid.

    Attributes
    ----------
    headings_deg : array (n,)
        The grid: ``k * step_deg``.
    frame : array (n,) int
        Position (into the input array) of the frame chosen for each bin, −1 for a gap.
    offset_deg : array (n,)
        Signed difference chosen frame − grid heading (NaN for a gap).
    gaps_deg : list of float
        Grid headings without a frame.
    """

    headings_deg: np.ndarray
    frame: np.ndarray
    offset_deg: np.ndarray
    gaps_deg: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return not self.gaps_deg


def check_step_deg(step_deg: float) -> int:
    """Number of grid headings for ``step_deg``; :class:`InputError` unless it divides 360° (at least 2 steps)."""
    if not step_deg > 0:
        raise ParameterError("step_deg", f"step_deg {step_deg:g}° must be positive")
    n = int(round(360.0 / step_deg))
    if abs(360.0 / step_deg - n) > 1e-9 or n < 2:
        raise ParameterError("step_deg", f"step_deg {step_deg:g}° must divide 360° into at least 2 equal steps")
    return n


def bin_headings(headings_deg: np.ndarray, step_deg: float = 5.0) -> HeadingBins:
    """Match frames to the nearest heading of a regular grid of ``step_deg`` over 360°.

    Each frame goes to the grid heading nearest its own (wrapping). When several
    frames fall into one bin the one nearest the grid heading wins (the earlier
    frame on an exact tie). Bins no frame falls into are gaps.

    Parameters
    ----------
    headings_deg : array (m,)
        Headings of the frames (any range; NaN frames are ignored).
    step_deg : float
        Grid step; ``360 / step_deg`` must be a whole number.
    """
    n = check_step_deg(step_deg)
    h = np.asarray(headings_deg, dtype=float)
    grid = np.arange(n) * step_deg
    frame = np.full(n, -1, dtype=np.int64)
    offset = np.full(n, np.nan)
    ok = np.flatnonzero(np.isfinite(h))
    if ok.size:
        hw = wrap_deg(h[ok])
        b = np.rint(hw / step_deg).astype(np.int64) % n
        d = angle_diff_deg(hw, grid[b])
        order = np.lexsort((ok, np.abs(d), b))  # by bin, then distance, then frame order
        b_sorted = b[order]
        first = np.ones(order.size, dtype=bool)
        first[1:] = b_sorted[1:] != b_sorted[:-1]
        win = order[first]
        frame[b[win]] = ok[win]
        offset[b[win]] = d[win]
    gaps = [float(g) for g in grid[frame < 0]]
    return HeadingBins(grid, frame, offset, gaps)


# --------------------------------------------------------------------------- curves of a dataset

@dataclass
class PlaceCurves:
    """One place's binned frames and familiarity curves."""

    place: str
    frames: np.ndarray          # dataset positions, one per heading bin
    trained_bin: int
    curves: dict[str, np.ndarray] = field(default_factory=dict)  # representation → (n,)


@dataclass
class RotationCurves:
    """Familiarity curves of every usable place (see :func:`rotation_curves`)."""

    headings_deg: np.ndarray
    step_deg: float
    trained_heading_deg: float
    representations: list[str]
    places: list[PlaceCurves]
    skipped: dict[str, str]
    parameters: dict[str, Any] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)

    def curve_array(self, representation: str) -> np.ndarray:
        """Curves of one representation stacked over places: (n_places, n_headings)."""
        return np.stack([p.curves[representation] for p in self.places])


def _usable_places(dataset, step_deg: float, min_frames: int = 2) -> tuple[list[tuple[str, HeadingBins]], dict[str, str]]:
    f = dataset.frames
    if (f["place"] == "").all():
        raise DatasetError(
            f"{dataset.root}: no frame has a place (rotation analysis needs the columns place and heading_deg filled "
            "for the frames of each turn on the spot)"
        )
    if f["heading_deg"].isna().all():
        raise DatasetError(
            f"{dataset.root}: no frame has a heading (rotation analysis needs the columns place and heading_deg filled "
            "for the frames of each turn on the spot)"
        )
    usable, skipped = [], {}
    for place in dataset.places():
        pos = np.flatnonzero((f["place"] == place).to_numpy())
        h = f["heading_deg"].to_numpy()[pos]
        known = np.isfinite(h)
        if known.sum() < min_frames:
            skipped[place] = f"{int(known.sum())} frame(s) with a heading: not a rotation sequence"
            continue
        bins = bin_headings(h, step_deg)
        if not bins.complete:
            cover = 360.0 - len(bins.gaps_deg) * step_deg
            shown = ", ".join(f"{g:g}" for g in bins.gaps_deg[:6]) + (" …" if len(bins.gaps_deg) > 6 else "")
            skipped[place] = (
                f"the turn covers {cover:g}° of 360° at a {step_deg:g}° step: no frame near heading(s) {shown}°"
            )
            continue
        usable.append((place, HeadingBins(bins.headings_deg, pos[bins.frame], bins.offset_deg, [])))
    return usable, skipped


def _place_job(ds, frames: np.ndarray, trained_bin: int, models: Mapping[str, Any],
               chunk_size: int) -> dict[str, np.ndarray]:
    """Encode one place's frames once per model and score them against its trained view."""
    from famcli.model import encode_frames

    vectors = encode_frames(ds, frames, models, chunk_size)
    return {name: score_against(X, X[trained_bin : trained_bin + 1], models[name]) for name, X in vectors.items()}


def score_against(X: np.ndarray, trained: np.ndarray, model) -> np.ndarray:
    """Familiarity of each row of ``X`` for a fresh memory of ``model`` fitted on ``trained`` (k, d)."""
    mem = model.new_memory()
    mem.fit(np.asarray(trained, dtype=np.float32))
    return np.asarray(mem.score_samples(np.asarray(X, dtype=np.float32)), dtype=float)


#: Heading steps :func:`infer_step_deg` chooses from: the whole degrees that divide 360° into ≥ 2 steps.
STEP_CHOICES_DEG = tuple(d for d in range(1, 181) if 360 % d == 0)


def infer_step_deg(dataset, minimum_deg: float = 5.0) -> float:
    """The heading step to analyse the turns of ``dataset`` at: ``minimum_deg``, or coarser where its frames are.

    The frames of a turn are spaced by the median difference between its neighbouring
    headings (wrapping; the median over places), rounded to 360°/n for whole n
    (72 frames in a turn: 5°). The step is the smallest of :data:`STEP_CHOICES_DEG`
    that is at least that spacing and at least ``minimum_deg`` (5°, the thesis's
    grid): a dataset cut from panoramas at 10° is analysed at 10°, any denser
    turn at ``minimum_deg``. Reads headings only (no image).

    Parameters
    ----------
    dataset : famcli.dataset.Dataset
    minimum_deg : float
        The finest step chosen (the analysis's default).

    Returns
    -------
    float
        The step in degrees; ``minimum_deg`` when no place has two frames with a heading.
    """
    f = dataset.frames
    headings = f["heading_deg"].to_numpy(dtype=float)
    places = f["place"].to_numpy()
    spacings = []
    for place in dataset.places():
        h = headings[places == place]
        h = np.unique(np.round(wrap_deg(h[np.isfinite(h)]), 6) % 360.0)
        if h.size < 2:
            continue
        spacings.append(float(np.median(np.diff(np.append(h, h[0] + 360.0)))))
    if not spacings:
        return float(minimum_deg)
    n = max(int(round(360.0 / float(np.median(spacings)))), 1)
    spacing = 360.0 / n
    for d in STEP_CHOICES_DEG:
        if d >= max(spacing, minimum_deg) - 1e-6:
            return float(d)
    return float(STEP_CHOICES_DEG[-1])


def check_turns(dataset, step_deg: float = 5.0, strict: bool = False) -> tuple[list[tuple[str, HeadingBins]], dict[str, str]]:
    """The places of ``dataset`` that have a complete turn at ``step_deg``, and why the others are skipped.

    Reads headings only, so that a dataset that cannot be analysed is refused
    before any texton is trained or frame encoded.

    Returns
    -------
    usable : list of (place, HeadingBins)
    skipped : dict place → reason

    Raises
    ------
    DatasetError
        No place/heading columns, no usable place (the reasons are listed), or
        (with ``strict``) any skipped place.
    """
    check_step_deg(step_deg)
    usable, skipped = _usable_places(dataset, step_deg)
    if strict and skipped:
        place, reason = next(iter(skipped.items()))
        raise DatasetError(f"{dataset.root}: place {place!r} cannot be analysed: {reason} (strict)")
    if not usable:
        reasons = "; ".join(f"{p}: {r}" for p, r in list(skipped.items())[:5])
        raise DatasetError(f"{dataset.root}: no place has a complete turn on the spot to analyse ({reasons})")
    return usable, skipped


def rotation_curves(
    dataset,
    models: Mapping[str, Any],
    trained_heading_deg: float = 180.0,
    step_deg: float = 5.0,
    strict: bool = False,
    n_jobs: int = 1,
    chunk_size: int = 128,
    progress_desc: str | None = "rotation",
) -> RotationCurves:
    """Familiarity curves of every rotation sequence in a dataset (docs/architecture.md §5).

    For each place, headings are binned onto a regular grid (:func:`bin_headings`);
    the trained view is the frame in the bin nearest ``trained_heading_deg``; the
    curve is the familiarity of every binned view against it, for each model
    (a fresh memory of the model per place). Each frame is encoded once per
    model; places are streamed from disk one at a time (``n_jobs`` places in
    parallel worker processes, joblib).

    Parameters
    ----------
    dataset : famcli.dataset.Dataset
    models : mapping name → famcli.model.FamiliarityModel
    trained_heading_deg, step_deg : float
    strict : bool
        Raise :class:`DatasetError` for the first place that has to be skipped.
    n_jobs : int
    chunk_size : int
        Frames read and encoded at once.

    Raises
    ------
    DatasetError
        No place/heading columns, no usable place (the reasons are listed), or
        (with ``strict``) any skipped place.
    """
    from famcli.infra.limits import worker_count
    from famcli.infra.progress import progress

    t0 = time.perf_counter()
    usable, skipped = check_turns(dataset, step_deg, strict)
    n = int(round(360.0 / step_deg))
    trained_bin = int(np.rint(wrap_deg(trained_heading_deg) / step_deg)) % n
    jobs = [(place, bins.frame) for place, bins in usable]
    args = (models, chunk_size)
    root = dataset
    workers = worker_count(n_jobs, len(jobs))
    if workers == 1:
        done = (_place_job(root, fr, trained_bin, *args) for _, fr in jobs)
    else:
        from joblib import Parallel, delayed

        # processes: a place's encode is partly Python (patch copies, per-texton counts), which threads
        # would serialise on the GIL; each worker's BLAS runs on one thread, so nothing oversubscribes.
        # A worker is sent its place's rows of the frame table, not the whole table.
        done = Parallel(n_jobs=workers, return_as="generator")(
            delayed(_place_job)(root.subset(fr), np.arange(len(fr)), trained_bin, *args) for _, fr in jobs)
    results = list(progress(done, desc=progress_desc or "", total=len(jobs), unit="place"))
    places = [PlaceCurves(place, fr, trained_bin, res) for (place, fr), res in zip(jobs, results)]
    grid = np.arange(n) * step_deg
    return RotationCurves(
        headings_deg=grid,
        step_deg=float(step_deg),
        trained_heading_deg=float(grid[trained_bin]),
        representations=list(models),
        places=places,
        skipped=skipped,
        timings_s={"curves": time.perf_counter() - t0},
    )


#: The per-place columns of :meth:`RotationMetrics.to_frame` (and ``places.csv``), after ``place, representation``.
PLACE_COLUMNS = ("boa_pct", "boa_left_deg", "boa_right_deg", "peak_deg", "peak_ratio", "correlation")


class RotationMetrics(dict):
    """What :func:`rotation_metrics` returns: a dict (its keys documented there) with a tidy view.

    :meth:`to_frame` gives the per-place metrics as a :class:`pandas.DataFrame`, one row per
    place × representation — the rows of ``places.csv`` that ``famcli analyze rotation`` writes.
    """

    def to_frame(self):
        """Per-place metrics: ``place, representation, boa_pct, boa_left_deg, boa_right_deg, peak_deg,
        peak_ratio, correlation`` (units in the names; peak ratio and correlation have none),
        then ``boa_pct_span_<s>_<unit>`` for every span of the sweep.

        Returns
        -------
        pandas.DataFrame
            Rows in the order of the representations, then of the places.
        """
        import pandas as pd

        unit = self["span_unit"]
        rows = []
        for rep, places in self["per_place"].items():
            for place, m in places.items():
                row = {"place": place, "representation": rep, **{k: m[k] for k in PLACE_COLUMNS}}
                row.update({f"boa_pct_span_{span}_{unit}": pct for span, pct in m["boa_pct_by_span"].items()})
                rows.append(row)
        return pd.DataFrame(rows)


def rotation_metrics(curves: RotationCurves, smoothing_spans: Sequence[float] = (0,), smoothing: str = "circular",
                     tie_tolerance: float = 0.0) -> RotationMetrics:
    """Per-place metrics and the smoothing sweep, and the Table III aggregates.

    Parameters
    ----------
    curves : RotationCurves
    smoothing_spans : sequence of float
        Spans of the sweep, in ``SPAN_UNITS[smoothing]`` (degrees for ``"circular"``,
        samples for ``"matlab"``); 0 is no smoothing.
    smoothing : {"circular", "matlab"}
        The reading (:func:`smooth_curves`).
    tie_tolerance : float
        Of :func:`basin_of_attraction`, for every BoA here.

    Returns
    -------
    RotationMetrics
        A dict (:meth:`RotationMetrics.to_frame`: the per-place rows as a DataFrame):
        ``per_place[rep][place]`` = {boa_pct, boa_left_deg, boa_right_deg, peak_deg,
        peak_ratio, correlation, boa_pct_by_span {span: pct},
        peak_offset_deg_by_span {span: signed offset of the smoothed curve's peak the
        BoA climbed to, from the trained heading}};
        ``table[rep]`` = {boa_mean_pct, boa_std_pct, peak_ratio_mean, peak_ratio_std,
        correlation_mean, correlation_std, n_places} (sample s.d., n − 1, as MATLAB's ``std``);
        ``smoothing[rep]`` = {span: mean BoA %}, ``smoothing_std[rep]``;
        ``peak_offset[rep]`` / ``peak_offset_std[rep]`` = {span: mean / s.d. of the
        absolute peak offset [deg]}; ``spans``, ``span_unit``, ``smoothing_method``,
        ``tie_tolerance``.
    """
    step, grid = curves.step_deg, curves.headings_deg
    tie_tolerance = check_tie_tolerance(tie_tolerance)
    per_place: dict[str, dict] = {}
    table: dict[str, dict] = {}
    smoothed_mean: dict[str, dict] = {}
    smoothed_std: dict[str, dict] = {}
    offset_mean: dict[str, dict] = {}
    offset_std: dict[str, dict] = {}
    spans = [float(s) for s in smoothing_spans]
    for span in spans:
        check_smoothing_span(span, grid.size, step, smoothing)
    for rep in curves.representations:
        F = curves.curve_array(rep)
        pr = np.atleast_1d(peak_ratio(F))
        cc = np.atleast_1d(circular_correlation(F))
        smoothed = {s: smooth_curves(F, s, step, smoothing) for s in spans}
        rows = {}
        boas = []
        by_span = {s: [] for s in spans}
        offsets = {s: [] for s in spans}
        for i, pc in enumerate(curves.places):
            b = basin_of_attraction(F[i], pc.trained_bin, tie_tolerance)
            boas.append(b.percent)
            span_pct, span_offset = {}, {}
            for s in spans:
                bs = basin_of_attraction(smoothed[s][i], pc.trained_bin, tie_tolerance)
                offset = float(angle_diff_deg(grid[bs.peak_index], grid[pc.trained_bin]))
                by_span[s].append(bs.percent)
                offsets[s].append(abs(offset))
                span_pct[f"{s:g}"] = bs.percent
                span_offset[f"{s:g}"] = offset
            rows[pc.place] = {
                "boa_pct": b.percent,
                "boa_left_deg": float(grid[b.left_index]),
                "boa_right_deg": float(grid[b.right_index]),
                "peak_deg": float(grid[b.peak_index]),
                "peak_ratio": float(pr[i]),
                "correlation": float(cc[i]),
                "boa_pct_by_span": span_pct,
                "peak_offset_deg_by_span": span_offset,
            }
        per_place[rep] = rows
        table[rep] = {
            "boa_mean_pct": _mean(boas), "boa_std_pct": _std(boas),
            "peak_ratio_mean": _mean(pr), "peak_ratio_std": _std(pr),
            "correlation_mean": _mean(cc), "correlation_std": _std(cc),
            "n_places": len(curves.places),
        }
        smoothed_mean[rep] = {f"{s:g}": _mean(v) for s, v in by_span.items()}
        smoothed_std[rep] = {f"{s:g}": _std(v) for s, v in by_span.items()}
        offset_mean[rep] = {f"{s:g}": _mean(v) for s, v in offsets.items()}
        offset_std[rep] = {f"{s:g}": _std(v) for s, v in offsets.items()}
    return RotationMetrics(
        per_place=per_place, table=table, smoothing=smoothed_mean, smoothing_std=smoothed_std, peak_offset=offset_mean,
        peak_offset_std=offset_std, spans=spans, span_unit=SPAN_UNITS[smoothing], smoothing_method=smoothing,
        tie_tolerance=tie_tolerance)


def _mean(v) -> float:
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def _std(v) -> float:
    """Sample standard deviation (n − 1, as MATLAB's ``std``); NaN for fewer than two values."""
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.std(ddof=1)) if v.size > 1 else float("nan")
