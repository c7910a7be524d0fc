"""Route geometry: the thesis's training routes, sampled at a fixed spacing, kept inside a world.

van Dalen (2016, §VII, Figs. 18-20) flies three routes of about 20 m in the
sports hall: turns whose angles are drawn from a normal distribution with
σ = 15°, "small, constant turns in alternating direction", and half a circle;
we add a straight one. The thesis does not say how often the σ = 15° turns come,
nor how small the alternating turns are; we turn every ``turn_every_m`` = 2 m and
alternate ±``turn_deg`` = 10° (both options).

Kinds (``start_m`` = (x0, y0), ``heading_deg`` = ψ0, arc length s in [0, length_m]):

- ``straight``: one segment at ψ0.
- ``turns``: segments of ``turn_every_m``; segment k has heading
  ψk = ψ0 + Σ_{i<=k} δi with δ0 = 0 and δi ~ N(0, σ²) (seeded).
- ``alternating``: ψk = ψ0 - (a/2)(-1)^k: every turn is a, alternately left
  and right (a = ``turn_deg``), around the mean direction ψ0.
- ``half-circle``: a 180° arc of radius R = length_m / π, turning left
  (counter-clockwise) or right; heading ψ0 + s/R along it.

Points are at s = 0, spacing, 2·spacing, … and at s = length_m; each carries
the heading of travel of the segment it starts (for the arc: its tangent).

Fitting into bounds (``bounds=(xmin, xmax, ymin, ymax)`` minus ``margin_m``):
with ``fit="shift-scale"`` (default) a route that leaves the box is first moved
by the smallest shift that brings it in; one larger than the box is scaled
about its start (lengths, turn spacing and radius by the same factor s < 1, the
same turn angles) and then shifted. The spacing stays ``spacing_m``. What was
done is in ``route.params["fit"]`` (``shift_m``, ``scale``). ``fit="shift"``
never scales, ``fit="error"`` never moves: a route that does not fit raises
:class:`~famcli.infra.errors.InputError`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import pandas as pd

from famcli.angles import angle_diff_deg, wrap_deg
from famcli.infra.atomic import atomic_file
from famcli.infra.errors import InputError, ParameterError
from famcli.infra.provenance import jsonable

__all__ = ["ROUTE_KINDS", "Route", "make_route"]

ROUTE_KINDS: tuple[str, ...] = ("straight", "turns", "alternating", "half-circle")
_CSV_COLUMNS = ("distance_m", "x_m", "y_m", "heading_deg")


@dataclass
class Route:
    """Points along a route: positions (metres), heading of travel (degrees), distance along it.

    Attributes
    ----------
    x_m, y_m : (n,) ndarray
        Positions, metres (REP-103).
    heading_deg : (n,) ndarray
        Direction of travel at each point, counter-clockwise from +x, in [0, 360).
    distance_m : (n,) ndarray
        Cumulative distance along the route from its first point.
    kind : str
        How it was made (one of :data:`ROUTE_KINDS`, or ``"csv"``).
    params : dict
        The parameters that made it (seed, fit, …).
    """

    x_m: np.ndarray
    y_m: np.ndarray
    heading_deg: np.ndarray
    distance_m: np.ndarray
    kind: str = ""
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.x_m = np.asarray(self.x_m, dtype=np.float64)
        self.y_m = np.asarray(self.y_m, dtype=np.float64)
        self.heading_deg = wrap_deg(np.asarray(self.heading_deg, dtype=np.float64))
        self.distance_m = np.asarray(self.distance_m, dtype=np.float64)
        n = len(self.x_m)
        if not (len(self.y_m) == len(self.heading_deg) == len(self.distance_m) == n):
            raise ParameterError("distance_m", "a route's x_m, y_m, heading_deg and distance_m must have one length")

    def __len__(self) -> int:
        return len(self.x_m)

    @property
    def length_m(self) -> float:
        """Total length along the route."""
        return float(self.distance_m[-1] - self.distance_m[0]) if len(self) else 0.0

    @property
    def xy_m(self) -> np.ndarray:
        """(n, 2) positions."""
        return np.stack([self.x_m, self.y_m], axis=-1)

    def poses(self, z_m: float = 0.0) -> np.ndarray:
        """(n, 4) x, y, z, heading_deg poses facing the direction of travel (for ``World.views``)."""
        return np.stack([self.x_m, self.y_m, np.full(len(self), float(z_m)), self.heading_deg], axis=-1)

    def reversed(self) -> "Route":
        """The same path walked from its end to its start (heading turned by 180°).

        Training "facing home" (thesis §VII: the route is learned flying backwards,
        camera towards home) stores the views of ``route.reversed()``'s poses at the
        points of ``route``.
        """
        params = dict(self.params, reversed=not self.params.get("reversed", False))
        return Route(
            self.x_m[::-1].copy(), self.y_m[::-1].copy(), wrap_deg(self.heading_deg[::-1] + 180.0),
            self.distance_m[-1] - self.distance_m[::-1], self.kind, params,
        )

    def turn_angles_deg(self) -> np.ndarray:
        """Signed heading changes between consecutive points (left positive), wrapped to [-180, 180)."""
        return angle_diff_deg(self.heading_deg[1:], self.heading_deg[:-1])

    def distance_to(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> np.ndarray | float:
        """Shortest distance from points to the route's polyline, metres (vectorised, in chunks)."""
        px = np.atleast_1d(np.asarray(x_m, dtype=np.float64)).ravel()
        py = np.atleast_1d(np.asarray(y_m, dtype=np.float64)).ravel()
        ax, ay = self.x_m[:-1], self.y_m[:-1]
        sx, sy = np.diff(self.x_m), np.diff(self.y_m)
        seg2 = sx * sx + sy * sy
        if len(self) < 2:
            out = np.hypot(px - self.x_m[0], py - self.y_m[0])
        else:
            out = np.empty(len(px))
            step = max(1, 2_000_000 // max(1, len(ax)))
            for i in range(0, len(px), step):
                qx, qy = px[i : i + step, None] - ax, py[i : i + step, None] - ay
                with np.errstate(invalid="ignore", divide="ignore"):
                    u = np.clip(np.where(seg2 > 0, (qx * sx + qy * sy) / seg2, 0.0), 0.0, 1.0)
                out[i : i + step] = np.hypot(qx - u * sx, qy - u * sy).min(axis=1)
        return out.reshape(np.shape(x_m)) if np.ndim(x_m) else float(out[0])

    def nearest(self, x_m: float, y_m: float) -> tuple[int, float]:
        """Index of the route point nearest to (x, y) and its distance, metres."""
        d = np.hypot(self.x_m - x_m, self.y_m - y_m)
        k = int(np.argmin(d))
        return k, float(d[k])

    # -- files ------------------------------------------------------------------------
    def to_csv(self, path: os.PathLike | str, overwrite: bool = False) -> None:
        """Write ``distance_m, x_m, y_m, heading_deg`` (atomically), with the parameters in a ``#`` line."""
        df = pd.DataFrame({"distance_m": self.distance_m, "x_m": self.x_m, "y_m": self.y_m, "heading_deg": self.heading_deg})
        header = "# famcli route " + json.dumps({"kind": self.kind, "params": jsonable(self.params)}, sort_keys=True)
        with atomic_file(path, overwrite=overwrite) as tmp:
            with open(tmp, "w", newline="") as fh:
                fh.write(header + "\n")
                df.to_csv(fh, index=False, float_format="%.6f")

    @classmethod
    def from_csv(cls, path: os.PathLike | str) -> "Route":
        """Read a route CSV: columns ``x_m, y_m`` (or ``x, y``) and optionally ``heading_deg``, ``distance_m``.

        A missing heading is the direction to the next point (the last point keeps
        the previous one); a missing distance is the cumulative path length.
        """
        path = os.fspath(path)
        if not os.path.isfile(path):
            raise InputError(f"route file not found: {path}")
        kind, params = "csv", {"file": path}
        try:
            with open(path, encoding="utf-8") as fh:
                first = fh.readline()
        except UnicodeDecodeError:
            raise InputError(f"{path}: not a UTF-8 text route CSV") from None
        if first.startswith("# famcli route "):
            try:
                meta = json.loads(first[len("# famcli route "):])
                kind, params = meta.get("kind", "csv"), dict(meta.get("params", {}), file=path)
            except json.JSONDecodeError:
                pass
        try:
            df = pd.read_csv(path, comment="#")
        except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: cannot read as a route CSV ({str(exc).splitlines()[0]})") from None
        cols = {c.strip(): c for c in df.columns}
        xk = "x_m" if "x_m" in cols else ("x" if "x" in cols else None)
        yk = "y_m" if "y_m" in cols else ("y" if "y" in cols else None)
        if xk is None or yk is None:
            raise InputError(f"{path}: a route CSV needs columns x_m, y_m (found {', '.join(map(str, df.columns)) or 'none'})")

        def numbers(name: str) -> np.ndarray:
            v = pd.to_numeric(df[cols[name]], errors="coerce").to_numpy(dtype=float)
            bad = ~np.isfinite(v)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                # the cell as the user wrote it (read again as text: pandas has made "nan" np.float64(nan))
                text = pd.read_csv(path, comment="#", dtype=str, keep_default_na=False)[cols[name]].iloc[i]
                raise InputError(f"{path}: row {i + 1}, column '{name}': {_cell_problem(text.strip(), v[i])}")
            return v

        x, y = numbers(xk), numbers(yk)
        if len(x) < 2:
            raise InputError(f"{path}: a route needs at least 2 points, found {len(x)}")
        if "heading_deg" in cols:
            h = numbers("heading_deg")
        else:
            h = np.degrees(np.arctan2(np.diff(y), np.diff(x)))
            h = np.append(h, h[-1])
        if "distance_m" in cols:
            d = numbers("distance_m")
        else:
            d = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        return cls(x, y, h, d, kind, params)


def _cell_problem(text: str, value: float) -> str:
    """Why a route CSV's cell (``text`` as written, parsed as ``value``) is no coordinate."""
    if text == "":
        return "empty (a number is needed)"
    if np.isinf(value) or text.lstrip("+-").lower() == "nan":
        return f"{text!r} is not a finite number"
    return f"{text!r} is not a number"


def _sample_polyline(
    start: np.ndarray, headings_deg: np.ndarray, every_m: float, length_m: float, spacing_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    s = _arc_samples(length_m, spacing_m)
    k = np.minimum((s / every_m).astype(np.int64), len(headings_deg) - 1)
    h = np.radians(headings_deg)
    seg = np.stack([np.cos(h), np.sin(h)], axis=-1) * every_m
    vertices = start + np.concatenate([np.zeros((1, 2)), np.cumsum(seg, axis=0)[:-1]])
    along = (s - k * every_m)[:, None]
    xy = vertices[k] + along * np.stack([np.cos(h[k]), np.sin(h[k])], axis=-1)
    return xy[:, 0], xy[:, 1], headings_deg[k], s


def _arc_samples(length_m: float, spacing_m: float) -> np.ndarray:
    n = int(np.floor(length_m / spacing_m + 1e-9))
    s = np.arange(n + 1) * spacing_m
    if length_m - s[-1] > 1e-9:
        s = np.append(s, length_m)
    return s


def _generate(kind: str, length_m: float, spacing_m: float, start: np.ndarray, heading_deg: float,
              every_m: float, deltas_deg: np.ndarray, turn_deg: float, turn_left: bool):
    if kind == "half-circle":
        radius = length_m / np.pi
        sign = 1.0 if turn_left else -1.0
        h0 = np.radians(heading_deg)
        centre = start + radius * np.array([np.cos(h0 + sign * np.pi / 2), np.sin(h0 + sign * np.pi / 2)])
        s = _arc_samples(length_m, spacing_m)
        phi = sign * s / radius
        ang = h0 - sign * np.pi / 2 + phi
        return centre[0] + radius * np.cos(ang), centre[1] + radius * np.sin(ang), heading_deg + np.degrees(phi), s
    n_seg = max(1, int(np.ceil(length_m / every_m - 1e-9)))
    if kind == "straight":
        headings = np.full(n_seg, float(heading_deg))
    elif kind == "turns":
        headings = heading_deg + np.cumsum(np.concatenate([[0.0], deltas_deg[: n_seg - 1]]))
    else:  # alternating
        headings = heading_deg - (turn_deg / 2.0) * (-1.0) ** np.arange(n_seg)
    return _sample_polyline(start, headings, every_m, length_m, spacing_m)


def _inner_box(bounds: Sequence[float], margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The lower and upper corners (x, y) of ``bounds`` shrunk by ``margin_m``."""
    b = np.asarray(bounds, dtype=np.float64).reshape(4)
    lo = np.array([b[0], b[2]]) + margin_m
    hi = np.array([b[1], b[3]]) - margin_m
    if np.any(hi <= lo):
        raise ParameterError("bounds", f"bounds {b.tolist()} minus a margin of {margin_m:g} m leave no room for a route")
    return lo, hi


def _fit_scale(x: np.ndarray, y: np.ndarray, lo: np.ndarray, hi: np.ndarray, fit: str, what: str,
               margin_m: float) -> float:
    """How much a route must shrink to fit [lo, hi] (1: it fits, or only needs a shift)."""
    pmin, pmax = np.array([x.min(), y.min()]), np.array([x.max(), y.max()])
    if np.all(pmin >= lo - 1e-9) and np.all(pmax <= hi + 1e-9):
        return 1.0
    extent = pmax - pmin
    too_big = np.any(extent > (hi - lo) + 1e-9)
    if fit == "error" or (fit == "shift" and too_big):
        raise InputError(
            f"{what} spans x [{pmin[0]:.2f}, {pmax[0]:.2f}], y [{pmin[1]:.2f}, {pmax[1]:.2f}] m, outside the bounds "
            f"x [{lo[0]:g}, {hi[0]:g}], y [{lo[1]:g}, {hi[1]:g}] m (margin {margin_m:g} m); use a shorter route or "
            "fit='shift-scale'"
        )
    if not too_big:
        return 1.0
    with np.errstate(divide="ignore"):
        return float(np.min(np.where(extent > 0, (hi - lo) / extent, np.inf)))


def make_route(
    kind: str,
    length_m: float = 20.0,
    spacing_m: float = 0.1,
    start_m: Sequence[float] = (0.0, 0.0),
    heading_deg: float = 0.0,
    turn_sigma_deg: float = 15.0,
    turn_every_m: float = 2.0,
    turn_deg: float = 10.0,
    turn_left: bool = True,
    seed: int = 0,
    bounds: Sequence[float] | None = None,
    margin_m: float = 0.5,
    fit: str = "shift-scale",
) -> Route:
    """Make one of the thesis's routes (module docstring has the geometry).

    Parameters
    ----------
    kind : {"straight", "turns", "alternating", "half-circle"}
    length_m : float
        Path length (thesis: about 20 m).
    spacing_m : float
        Distance between consecutive points (the views a route stores).
    start_m, heading_deg : start position (x, y) and initial heading of travel.
    turn_sigma_deg : float
        σ of the turn angles of ``turns`` (thesis: 15°).
    turn_every_m : float
        Segment length between turns (``turns``, ``alternating``).
    turn_deg : float
        Size of each alternating turn.
    turn_left : bool
        Direction of the half circle.
    seed : int
        Seeds the turn angles: the same seed gives the same route.
    bounds : (xmin, xmax, ymin, ymax), optional
        Keep the route inside this box shrunk by ``margin_m`` (see ``fit``).
    fit : {"shift-scale", "shift", "error"}

    Returns
    -------
    Route
    """
    if kind not in ROUTE_KINDS:
        raise ParameterError("kind", f"unknown route kind {kind!r} (choose {', '.join(ROUTE_KINDS)})")
    if fit not in ("shift-scale", "shift", "error"):
        raise ParameterError("fit", f"unknown fit {fit!r} (choose shift-scale, shift or error)")
    for name, v in (("length_m", length_m), ("spacing_m", spacing_m), ("turn_every_m", turn_every_m)):
        if not (np.isfinite(v) and v > 0):
            raise ParameterError(name, f"route {name} must be positive, got {v}")
    start = np.asarray(start_m, dtype=np.float64).reshape(2)
    rng = np.random.default_rng(seed)
    n_seg = max(1, int(np.ceil(length_m / turn_every_m - 1e-9)))
    deltas = rng.normal(0.0, turn_sigma_deg, size=n_seg) if kind == "turns" else np.zeros(n_seg)

    def generate(scale: float):
        return _generate(kind, length_m * scale, spacing_m, start, float(heading_deg), turn_every_m * scale, deltas,
                         float(turn_deg), bool(turn_left))

    x, y, h, s = generate(1.0)
    scale, shift = 1.0, np.zeros(2)
    if bounds is not None:
        lo, hi = _inner_box(bounds, margin_m)
        scale = _fit_scale(x, y, lo, hi, fit, f"a {kind} route of {length_m:g} m from ({start[0]:g}, {start[1]:g})",
                           margin_m)
        if scale != 1.0:
            x, y, h, s = generate(scale)
        # Smallest shift bringing [pmin, pmax] into [lo, hi]: 0 where it already is.
        pmin, pmax = np.array([x.min(), y.min()]), np.array([x.max(), y.max()])
        shift = np.clip(0.0, lo - pmin, np.maximum(lo - pmin, hi - pmax))
        x, y = x + shift[0], y + shift[1]
    params = {
        "kind": kind, "length_m": float(length_m), "spacing_m": float(spacing_m), "start_m": [float(v) for v in start],
        "heading_deg": float(heading_deg), "seed": int(seed),
        "fit": {"mode": fit, "scale": scale, "shift_m": [float(v) for v in shift],
                "bounds": None if bounds is None else [float(v) for v in bounds], "margin_m": float(margin_m)},
    }
    if kind == "turns":
        params.update(turn_sigma_deg=float(turn_sigma_deg), turn_every_m=float(turn_every_m))
    elif kind == "alternating":
        params.update(turn_deg=float(turn_deg), turn_every_m=float(turn_every_m))
    elif kind == "half-circle":
        params.update(turn_left=bool(turn_left), radius_m=float(length_m * scale / np.pi))
    return Route(x, y, h, s, kind, params)
