"""Translation at one heading: familiarity maps, local optima, steepest-ascent arrows.

Thesis Figs. 13, 14, 17 and Table II (docs/architecture.md §5): views with one fixed heading at
places on a grid (or scattered) are compared against a reference view (the centre
place by default). The map's local optima are strict maxima over the
8-neighbourhood on a grid, or over Delaunay neighbours for scattered places; the
global maximum counts as one. Arrows point to the neighbour with the steepest
familiarity increase (rise per metre).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from famcli.angles import angle_diff_deg
from famcli.infra.errors import DatasetError, ParameterError

__all__ = [
    "GridLayout",
    "TranslationResult",
    "local_optima_grid",
    "local_optima_scattered",
    "count_local_optima",
    "OPTIMA_DEFINITIONS",
    "familiar_region_fraction",
    "delaunay_neighbours",
    "grid_neighbours",
    "steepest_ascent_vectors",
    "detect_grid",
    "translation_views",
    "centre_place",
    "translation_maps",
]

_OFFSETS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def local_optima_grid(familiarity_2d: np.ndarray) -> np.ndarray:
    """Strict local maxima of a map over the 8-neighbourhood.

    A cell is a local optimum when it is higher than every neighbour that has a
    value; NaN cells are never optima and are ignored as neighbours (so a cell
    whose neighbours are all NaN counts). Equal neighbours (a plateau) make no
    optimum. The global maximum is an optimum like any other (if strict).

    Parameters
    ----------
    familiarity_2d : array (ny, nx)

    Returns
    -------
    array (ny, nx) bool
    """
    f = np.asarray(familiarity_2d, dtype=float)
    if f.ndim != 2:
        raise ParameterError("familiarity_2d", f"expected a 2-D map, got shape {f.shape}")
    padded = np.pad(f, 1, constant_values=np.nan)
    ny, nx = f.shape
    is_max = np.isfinite(f)
    for dy, dx in _OFFSETS:
        nb = padded[1 + dy : 1 + dy + ny, 1 + dx : 1 + dx + nx]
        # a NaN neighbour compares False, so it never disqualifies a cell
        is_max &= ~(nb >= f)
    return is_max


#: The definitions of a local optimum Table II's counts are shown under (the thesis states none): name →
#: (boundary cells counted, plateau tolerance as a fraction of the map's range).
OPTIMA_DEFINITIONS: dict[str, tuple[bool, float]] = {
    "strict, edges in": (True, 0.0),
    "strict, edges out": (False, 0.0),
    "plateau 1 %, edges in": (True, 0.01),
    "plateau 1 %, edges out": (False, 0.01),
}


def count_local_optima(familiarity_2d: np.ndarray, boundary: bool = True, plateau_tolerance: float = 0.0) -> int:
    """Number of local optima of a grid map under one definition.

    With ``plateau_tolerance`` 0 this is the count of :func:`local_optima_grid` (strict maxima over the
    8-neighbourhood). With a tolerance t > 0 a cell is a candidate when no neighbour exceeds it by more than
    t × (max − min) of the map, and each 8-connected group of candidates counts once (a flat top is one
    optimum, not none). ``boundary=False`` drops optima on the grid's outer ring (a map's edge is where
    the grid ends, not where familiarity peaks).

    Parameters
    ----------
    familiarity_2d : array (ny, nx)
        NaN cells are never optima and are ignored as neighbours.
    boundary : bool
        Count optima on the outer ring of cells.
    plateau_tolerance : float
        Fraction of the map's range within which neighbours count as level.

    Returns
    -------
    int
    """
    from scipy import ndimage

    f = np.asarray(familiarity_2d, dtype=float)
    if f.ndim != 2:
        raise ParameterError("familiarity_2d", f"expected a 2-D map, got shape {f.shape}")
    if not (np.isfinite(plateau_tolerance) and plateau_tolerance >= 0):
        raise ParameterError("plateau_tolerance", f"plateau_tolerance must be ≥ 0, got {plateau_tolerance}")
    finite = np.isfinite(f)
    if not finite.any():
        return 0
    if plateau_tolerance == 0:
        optima = local_optima_grid(f)
    else:
        tol = plateau_tolerance * float(np.nanmax(f) - np.nanmin(f))
        padded = np.pad(f, 1, constant_values=np.nan)
        ny, nx = f.shape
        optima = finite.copy()
        for dy, dx in _OFFSETS:
            nb = padded[1 + dy : 1 + dy + ny, 1 + dx : 1 + dx + nx]
            optima &= ~(nb > f + tol)
    labels, n = ndimage.label(optima, structure=np.ones((3, 3), dtype=bool))
    if boundary:
        return int(n)
    inner = np.zeros_like(optima)
    inner[1:-1, 1:-1] = True
    # a group reaching the outer ring is an edge optimum
    edge_groups = set(np.unique(labels[optima & ~inner]).tolist())
    return int(sum(1 for k in range(1, n + 1) if k not in edge_groups))


def familiar_region_fraction(familiarity_2d: np.ndarray, level: float = 0.9) -> float:
    """Share of a map's places at least ``level`` of the way from its least to its most familiar value.

    The "region of optimal familiarity" thesis §V-B sets raw pixels' distinct peak against: 1 / n for a
    single peak, larger when many places look nearly as familiar as the best one.

    Parameters
    ----------
    familiarity_2d : array
        Any shape; NaN places are left out.
    level : float
        In (0, 1].

    Returns
    -------
    float
    """
    f = np.asarray(familiarity_2d, dtype=float)
    f = f[np.isfinite(f)]
    if not 0 < level <= 1:
        raise ParameterError("level", f"level must be in (0, 1], got {level}")
    if f.size == 0:
        raise ParameterError("familiarity_2d", "the map has no finite values")
    lo, hi = float(f.min()), float(f.max())
    if hi == lo:
        return 1.0
    return float(np.mean((f - lo) / (hi - lo) >= level))


def _csr_from_pairs(n: int, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pairs = np.unique(np.concatenate([pairs, pairs[:, ::-1]]), axis=0) if len(pairs) else np.empty((0, 2), int)
    order = np.lexsort((pairs[:, 1], pairs[:, 0])) if len(pairs) else np.empty(0, int)
    pairs = pairs[order]
    indptr = np.searchsorted(pairs[:, 0], np.arange(n + 1)) if len(pairs) else np.zeros(n + 1, int)
    return indptr.astype(np.int64), pairs[:, 1].astype(np.int64)


def delaunay_neighbours(points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neighbours of scattered points through a Delaunay triangulation (scipy), as CSR.

    Returns ``(indptr, indices)``: the neighbours of point ``i`` are
    ``indices[indptr[i]:indptr[i+1]]``. Fewer than three points, or points on one
    line, have no triangulation: then neighbours are the adjacent points in order
    along the line.
    """
    from scipy.spatial import Delaunay, QhullError

    p = np.asarray(points_xy, dtype=float)
    n = len(p)
    if n >= 3:
        try:
            tri = Delaunay(p)
            return tuple(np.asarray(a, dtype=np.int64) for a in tri.vertex_neighbor_vertices)
        except QhullError:
            pass  # collinear: fall through to the 1-D ordering
    if n < 2:
        return np.zeros(n + 1, dtype=np.int64), np.empty(0, dtype=np.int64)
    centred = p - p.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    order = np.argsort(centred @ axis, kind="stable")
    pairs = np.stack([order[:-1], order[1:]], axis=1)
    return _csr_from_pairs(n, pairs)


def grid_neighbours(ix: np.ndarray, iy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """8-neighbourhood of points at integer grid cells ``(ix, iy)``, as CSR (see :func:`delaunay_neighbours`)."""
    ix, iy = np.asarray(ix, dtype=np.int64), np.asarray(iy, dtype=np.int64)
    n = len(ix)
    cell = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(ix, iy))}
    pairs = [(k, cell[(int(a) + dx, int(b) + dy)]) for k, (a, b) in enumerate(zip(ix, iy))
             for dy, dx in _OFFSETS if (int(a) + dx, int(b) + dy) in cell]
    return _csr_from_pairs(n, np.asarray(pairs, dtype=np.int64).reshape(-1, 2))


def _neighbour_max(values: np.ndarray, indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    n = len(values)
    counts = np.diff(indptr)
    out = np.full(n, -np.inf)
    has = counts > 0
    if indices.size:
        red = np.maximum.reduceat(values[indices], indptr[:-1][has])
        out[has] = red
    return out


def local_optima_scattered(points_xy: np.ndarray, familiarity: np.ndarray,
                           neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Strict local maxima of familiarity at scattered places, over Delaunay neighbours.

    Parameters
    ----------
    points_xy : array (n, 2)
        Positions in metres.
    familiarity : array (n,)
        NaN values are never optima and do not disqualify their neighbours.
    neighbours : (indptr, indices), optional
        Precomputed neighbours (default: :func:`delaunay_neighbours`).

    Returns
    -------
    array (n,) bool
    """
    f = np.asarray(familiarity, dtype=float)
    indptr, indices = neighbours if neighbours is not None else delaunay_neighbours(points_xy)
    vals = np.where(np.isfinite(f), f, -np.inf)
    return np.isfinite(f) & (vals > _neighbour_max(vals, indptr, indices))


def steepest_ascent_vectors(points_xy: np.ndarray, familiarity: np.ndarray,
                            neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Displacement to the neighbour with the steepest familiarity increase (arrows of Figs. 13, 14, 17).

    For each place the slope to each neighbour is (F[j] − F[i]) / ‖p[j] − p[i]‖;
    the arrow is ``p[j] − p[i]`` (metres) for the neighbour of largest positive
    slope, and zero where no neighbour is higher (a local optimum) or F is NaN.

    Parameters
    ----------
    points_xy : array (n, 2)
    familiarity : array (n,)
    neighbours : (indptr, indices), optional
        Default: Delaunay neighbours.

    Returns
    -------
    array (n, 2)
    """
    p = np.asarray(points_xy, dtype=float)
    f = np.asarray(familiarity, dtype=float)
    n = len(p)
    indptr, indices = neighbours if neighbours is not None else delaunay_neighbours(p)
    out = np.zeros((n, 2))
    if indices.size == 0:
        return out
    src = np.repeat(np.arange(n), np.diff(indptr))
    d = p[indices] - p[src]
    dist = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (f[indices] - f[src]) / np.where(dist > 0, dist, np.nan)
    slope = np.where(np.isfinite(slope), slope, -np.inf)
    # per source: index of the maximum slope (sort by source, then slope)
    order = np.lexsort((-slope, src))
    first = np.ones(order.size, dtype=bool)
    first[1:] = src[order][1:] != src[order][:-1]
    best = order[first]
    rising = slope[best] > 0
    out[src[best][rising]] = d[best][rising]
    return out


@dataclass(frozen=True)
class GridLayout:
    """Places on a regular grid: unique coordinates and each place's cell (or scattered: ``is_grid`` False)."""

    is_grid: bool
    xs_m: np.ndarray
    ys_m: np.ndarray
    ix: np.ndarray
    iy: np.ndarray
    spacing_m: tuple[float, float] | None = None


def _regular_levels(v: np.ndarray, tol_m: float) -> tuple[np.ndarray, np.ndarray] | None:
    order = np.sort(v)
    levels = [order[0]]
    for x in order[1:]:
        if x - levels[-1] > tol_m:
            levels.append(x)
    levels = np.asarray(levels)
    idx = np.abs(v[:, None] - levels[None, :]).argmin(axis=1)
    if levels.size > 2:
        steps = np.diff(levels)
        if np.max(np.abs(steps - steps.mean())) > max(tol_m, 0.05 * steps.mean()):
            return None
    return levels, idx


def detect_grid(points_xy: np.ndarray, tol_m: float = 1e-3) -> GridLayout:
    """Decide whether places lie on a regular x–y grid (spacing uniform to 5 %, one place per node).

    Missing nodes are allowed (they become NaN cells). Anything else is scattered.
    """
    p = np.asarray(points_xy, dtype=float)
    lx = _regular_levels(p[:, 0], tol_m)
    ly = _regular_levels(p[:, 1], tol_m)
    if lx is not None and ly is not None:
        (xs, ix), (ys, iy) = lx, ly
        cells = set(zip(ix.tolist(), iy.tolist()))
        if len(cells) == len(p) and len(xs) * len(ys) <= 2 * len(p) and min(len(xs), len(ys)) >= 2:
            sx = float(np.diff(xs).mean()) if len(xs) > 1 else 0.0
            sy = float(np.diff(ys).mean()) if len(ys) > 1 else 0.0
            return GridLayout(True, xs, ys, ix, iy, (sx, sy))
    return GridLayout(False, np.unique(p[:, 0]), np.unique(p[:, 1]), np.zeros(len(p), int), np.zeros(len(p), int))


@dataclass
class TranslationResult:
    """Familiarity maps of a translation dataset (see :func:`translation_maps`)."""

    places: list[str]
    points_xy: np.ndarray
    frames: np.ndarray
    headings_deg: np.ndarray
    heading_deg: float
    reference: str
    layout: GridLayout
    familiarity: dict[str, np.ndarray] = field(default_factory=dict)
    optima: dict[str, np.ndarray] = field(default_factory=dict)
    arrows: dict[str, np.ndarray] = field(default_factory=dict)
    timings_s: dict[str, float] = field(default_factory=dict)

    def grid(self, values: np.ndarray) -> np.ndarray:
        """Values on the (ny, nx) grid, NaN at empty nodes (grid layouts only)."""
        out = np.full((len(self.layout.ys_m), len(self.layout.xs_m)), np.nan)
        out[self.layout.iy, self.layout.ix] = values
        return out

    def n_optima(self, representation: str) -> int:
        return int(np.count_nonzero(self.optima[representation]))

    def to_frame(self, dataset=None):
        """The maps as a tidy :class:`pandas.DataFrame`: one row per representation × place.

        Parameters
        ----------
        dataset : famcli.dataset.Dataset, optional
            The analysed dataset: adds its frame file names (``file``), as ``map.csv`` has them.

        Returns
        -------
        pandas.DataFrame
            Columns ``place, x, y`` (metres, the dataset's frame convention), ``heading_deg``,
            [``file``,] ``representation, familiarity, local_optimum, ascent_dx_m, ascent_dy_m,
            reference``: with ``dataset``, the columns and rows of ``map.csv``.
        """
        import pandas as pd

        parts = []
        for r in self.familiarity:
            part = {"place": self.places, "x": self.points_xy[:, 0], "y": self.points_xy[:, 1],
                    "heading_deg": self.headings_deg}
            if dataset is not None:
                part["file"] = dataset.frames["file"].to_numpy()[self.frames]
            part.update({"representation": r, "familiarity": self.familiarity[r], "local_optimum": self.optima[r],
                         "ascent_dx_m": self.arrows[r][:, 0], "ascent_dy_m": self.arrows[r][:, 1],
                         "reference": np.asarray(self.places) == self.reference})
            parts.append(pd.DataFrame(part))
        return pd.concat(parts, ignore_index=True)


def translation_views(dataset, heading_deg: float | None = None, heading_tolerance_deg: float = 10.0):
    """One view per place at (nearest) one heading.

    Places are the ``place`` column, or when that is empty, distinct (x, y)
    positions (to the millimetre). Each place contributes its frame nearest to
    ``heading_deg`` if within ``heading_tolerance_deg``; without ``heading_deg``
    the dataset must show a single heading (all within the tolerance of the first
    frame's) or frames without headings, one per place.

    Returns
    -------
    places : list of str
    frames : array (n,) int, dataset positions
    points_xy : array (n, 2)
    headings_deg : array (n,)
    heading_deg : float
        The heading used (NaN when the frames have none).
    missing : list of str
        Places without a view within the tolerance (left out).
    """
    f = dataset.frames
    need = "translation analysis needs the columns x and y filled (and heading_deg, or place) for each view"
    if f["x"].isna().all() or f["y"].isna().all():
        raise DatasetError(f"{dataset.root}: no frame has a position ({need})")
    pos_ok = f["x"].notna() & f["y"].notna()
    h_all = f["heading_deg"].to_numpy()
    if heading_deg is None:
        hk = h_all[np.isfinite(h_all) & pos_ok.to_numpy()]
        if hk.size:
            spread = np.abs(angle_diff_deg(hk, hk[0]))
            if spread.max() > heading_tolerance_deg:
                shown = ", ".join(f"{v:g}" for v in np.unique(np.round(hk))[:8])
                raise ParameterError("heading_deg", f"{dataset.root}: frames face several headings ({shown}°…); "
                                                    "choose one (heading_deg)")
            heading_deg = float((hk[0] + np.mean(angle_diff_deg(hk, hk[0]))) % 360.0)
    if f["place"].ne("").any():
        keys = f["place"].to_numpy()
        keys = np.where(keys == "", None, keys)
    else:
        keys = np.array([f"x{x:.3f}_y{y:.3f}" if np.isfinite(x) and np.isfinite(y) else None
                         for x, y in zip(f["x"], f["y"])], dtype=object)
    places, frames, missing = [], [], []
    for key in dict.fromkeys(k for k in keys if k is not None):
        pos = np.flatnonzero((keys == key) & pos_ok.to_numpy())
        if not pos.size:
            continue
        if heading_deg is not None:
            h = h_all[pos]
            finite = np.isfinite(h)
            # a frame without a heading is never the nearest (no inf through the angle arithmetic)
            d = np.full(h.shape, np.inf)
            d[finite] = np.abs(angle_diff_deg(h[finite], heading_deg))
            j = int(np.argmin(d))
            if not d[j] <= heading_tolerance_deg:
                missing.append(str(key))
                continue
            frames.append(int(pos[j]))
        else:
            frames.append(int(pos[0]))
        places.append(str(key))
    if len(places) < 2:
        what = f" at heading {heading_deg:g}° ± {heading_tolerance_deg:g}°" if heading_deg is not None else ""
        raise DatasetError(f"{dataset.root}: fewer than two places with a view{what} ({need})")
    frames = np.asarray(frames, dtype=np.int64)
    pts = f[["x", "y"]].to_numpy(dtype=float)[frames]
    return places, frames, pts, h_all[frames], (float(heading_deg) if heading_deg is not None else float("nan")), missing


def centre_place(points_xy: np.ndarray) -> int:
    """Index of the place nearest the centre of the places' bounding box (first on ties)."""
    p = np.asarray(points_xy, dtype=float)
    centre = (p.min(axis=0) + p.max(axis=0)) / 2.0
    return int(np.argmin(np.hypot(*(p - centre).T)))


def translation_maps(
    dataset,
    models: Mapping[str, Any],
    heading_deg: float | None = None,
    heading_tolerance_deg: float = 10.0,
    reference: str | None = None,
    chunk_size: int = 128,
) -> TranslationResult:
    """Familiarity of each place's view against a reference view, per model.

    Parameters
    ----------
    dataset : famcli.dataset.Dataset
    models : mapping name → famcli.model.FamiliarityModel
    heading_deg, heading_tolerance_deg : float
        See :func:`translation_views`.
    reference : str, optional
        Place name of the reference view (default: :func:`centre_place`).

    Raises
    ------
    InputError
        ``reference`` is not a place (the message lists those that are).
    """
    from famcli.analysis.rotation import score_against
    from famcli.frames import encode_frames

    t0 = time.perf_counter()
    places, frames, pts, heads, heading, _missing = translation_views(dataset, heading_deg, heading_tolerance_deg)
    if reference is None:
        ref = centre_place(pts)
    elif reference in places:
        ref = places.index(reference)
    else:
        shown = ", ".join(places[:30]) + (" …" if len(places) > 30 else "")
        raise ParameterError("reference", f"reference {reference!r} is not a place with a view in {dataset.root} (places: {shown})")
    layout = detect_grid(pts)
    nbrs = grid_neighbours(layout.ix, layout.iy) if layout.is_grid else delaunay_neighbours(pts)
    vectors = encode_frames(dataset, frames, models, chunk_size)
    result = TranslationResult(places, pts, frames, heads, heading, places[ref], layout)
    for name, model in models.items():
        X = vectors[name]
        F = score_against(X, X[ref : ref + 1], model)
        result.familiarity[name] = F
        if layout.is_grid:
            result.optima[name] = local_optima_grid(result.grid(F))[layout.iy, layout.ix]
        else:
            result.optima[name] = local_optima_scattered(pts, F, nbrs)
        result.arrows[name] = steepest_ascent_vectors(pts, F, nbrs)
    result.timings_s["maps"] = time.perf_counter() - t0
    return result
