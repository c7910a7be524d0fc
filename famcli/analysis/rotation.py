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

import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from famcli.analysis.curves import (  # re-exported: the rotation API as before the split
    BoA,
    climb_to_maximum,
    check_tie_tolerance,
    basin_of_attraction,
    peak_ratio,
    circular_correlation,
    moving_average_weights,
    circular_moving_average,
    matlab_smooth,
    check_smoothing_span,
    smooth_curves,
    SMOOTHING_METHODS,
    SPAN_UNITS,
)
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
    from famcli.frames import encode_frames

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
        from famcli.infra.threads import parallel_threads

        with parallel_threads(workers):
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
