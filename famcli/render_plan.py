"""What a rendered recording holds, planned before any frame is drawn: the Cyberzoo layout, the realism
(blur, noise, exposure), the routes and the places (``famcli datasets render``; :mod:`famcli.render`
draws it)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from famcli.infra.errors import InputError, ParameterError
from famcli.routes import ROUTE_KINDS
from famcli.worlds.base import camera_height_m

__all__ = ["CyberzooLayout", "Realism", "RoutePlan", "RecordingPlan", "grid_places", "plan_recording",
           "rotation_headings_deg", "TURN_FORMATS"]

_MARGIN_M = 0.25  # keep poses this far inside the world's walls

#: How a recording's turns are written (:attr:`CyberzooLayout.turns`).
TURN_FORMATS = ("videos", "dataset")


@dataclass
class CyberzooLayout:
    """Parameters of a Cyberzoo-style recording (defaults follow the thesis).

    Parameters
    ----------
    grid : int or (int, int)
        Rotation places per side (thesis Cyberzoo: 5 × 5), or (along x, along y) for a
        rectangular grid (thesis Table I's sports hall: 11 × 21 = 231 places).
    spacing_m : float or None
        Distance between rotation places (thesis: 1 m). None: 1 m, shrunk (with
        a note) if the grid does not fit inside the world.
    headings : int
        Frames per full turn (≥ 72 gives ≤ 5° steps, as the thesis analyses).
    translation_grid : int or (int, int)
        Still places per side (N × N), or (NX, NY) along x and y: a grid over a rectangular room.
    translation_spacing_m : float or None
        None: the translation grid covers the rotation grid's extent.
    translation_heading_deg : float
        Heading of every still.
    start_heading_deg : float
        Heading of the first frame of every turn.
    height_m : float or None
        Camera height (world z); None: :func:`famcli.worlds.base.camera_height_m`
        (a panorama room's capture height, else the world's ``default_z_m``, else 1 m).
    routes : sequence of str
        Route kinds to record (:data:`ROUTE_KINDS`).
    route_length_m : float or None
        Length of every route; None: 4 m, shrunk (with a note) to fit a small world.
    route_speed_m_s : float
        Flight speed along a route (thesis: 0.5 m/s).
    fps : float
        Frame rate of the videos and the bags.
    turn_sigma_deg : float
        σ of the random turns of the ``turns`` route (thesis: 15°).
    bag_format : {'ros2', 'ros1'}
    turns : {'videos', 'dataset'}
        How the turns are written: one MP4 per place with ``placements.csv`` (what
        ``extract video --rotation`` reads, as a real camera's turns arrive), or one
        dataset of frames labelled with place, position and nominal heading (as a
        simulator's frames are: no video compression, nothing to extract).
    supersample : int
        Render each frame at this many times its width and height and shrink it by
        area averaging (``cv2.INTER_AREA``), as a sensor of the smaller size
        integrates light; 1 renders it directly.
    seed : int
        Seeds the routes and the realism options.
    """

    grid: int | tuple[int, int] = 5
    spacing_m: float | None = None
    headings: int = 72
    translation_grid: int | tuple[int, int] = 7
    translation_spacing_m: float | None = None
    translation_heading_deg: float = 0.0
    start_heading_deg: float = 0.0
    height_m: float | None = None
    routes: Sequence[str] = ROUTE_KINDS
    route_length_m: float | None = None
    route_speed_m_s: float = 0.5
    fps: float = 10.0
    turn_sigma_deg: float = 15.0
    bag_format: str = "ros2"
    turns: str = "videos"
    supersample: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        if min(self.grid_xy) < 1:
            raise ParameterError("grid", f"grid must be at least 1, got {min(self.grid_xy)}")
        if min(self.translation_grid_xy) < 1:
            raise ParameterError("translation_grid", f"translation_grid must be at least 1, got {self.translation_grid}")
        if self.headings < 4:
            raise ParameterError("headings", f"headings must be at least 4 (got {self.headings}); the thesis uses 72 "
                                             "(5° steps)")
        for name in ("spacing_m", "translation_spacing_m", "route_length_m"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ParameterError(name, f"{name} must be positive, got {v}")
        for name in ("route_speed_m_s", "fps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(name, f"{name} must be positive, got {v}")
        bad = [r for r in self.routes if r not in ROUTE_KINDS]
        if bad:
            raise ParameterError("routes", f"unknown route kind {bad[0]!r} in routes; choose from {', '.join(ROUTE_KINDS)}")
        if self.bag_format not in ("ros2", "ros1"):
            raise ParameterError("bag_format", f"bag_format must be ros2 or ros1, got {self.bag_format!r}")
        if self.turns not in TURN_FORMATS:
            raise ParameterError("turns", f"turns must be one of {', '.join(TURN_FORMATS)}, got {self.turns!r}")
        if not (isinstance(self.supersample, (int, np.integer)) and self.supersample >= 1):
            raise ParameterError("supersample", f"supersample must be a whole number ≥ 1, got {self.supersample!r}")

    @property
    def grid_xy(self) -> tuple[int, int]:
        """Rotation places along x and along y."""
        g = self.grid
        return (int(g), int(g)) if np.ndim(g) == 0 else (int(g[0]), int(g[1]))

    @property
    def translation_grid_xy(self) -> tuple[int, int]:
        """Translation stills along x and along y."""
        g = self.translation_grid
        return (int(g), int(g)) if np.ndim(g) == 0 else (int(g[0]), int(g[1]))


@dataclass
class Realism:
    """Imperfections of a real recording, all off by default.

    Parameters
    ----------
    wobble_m : float
        Amplitude of the camera-height wobble (metres; sinusoid at 0.2–0.5 Hz,
        random phase).
    yaw_jitter_deg : float
        σ of the per-frame heading increment of a turn (degrees); the turn
        still closes at 360°. Routes get ``N(0, σ)`` heading noise per frame.
    exposure_drift : float
        Relative amplitude of a slow gain drift over each sequence (0.1 = ±10 %).
    noise_sigma : float
        σ of additive Gaussian sensor noise, 8-bit levels.
    motion_blur : float
        Fraction (0–1) of each frame's horizontal image motion smeared by a
        box kernel (exposure time / frame interval).
    jpeg_quality : int or None
        JPEG round trip of every frame at this quality (1–100).
    seed : int
    """

    wobble_m: float = 0.0
    yaw_jitter_deg: float = 0.0
    exposure_drift: float = 0.0
    noise_sigma: float = 0.0
    motion_blur: float = 0.0
    jpeg_quality: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("wobble_m", "yaw_jitter_deg", "exposure_drift", "noise_sigma", "motion_blur"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(name, f"{name} must not be negative, got {v}")
        if self.motion_blur > 1:
            raise ParameterError("motion_blur", f"motion_blur is a fraction of the frame interval (0–1), "
                                                f"got {self.motion_blur}")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise ParameterError("jpeg_quality", f"jpeg_quality must be within 1–100, got {self.jpeg_quality}")

    @property
    def active(self) -> bool:
        return bool(self.wobble_m or self.yaw_jitter_deg or self.exposure_drift or self.noise_sigma
                    or self.motion_blur or self.jpeg_quality)

    def rng(self, stream: int) -> np.random.Generator:
        """An independent generator per sequence, so sequences do not depend on each other's order."""
        return np.random.default_rng([self.seed, 7919, stream])

    def height_wobble_m(self, t_s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Height offsets at times ``t_s`` (zero when off)."""
        if not self.wobble_m:
            return np.zeros_like(t_s, dtype=float)
        f_hz = rng.uniform(0.2, 0.5)
        return self.wobble_m * np.sin(2 * np.pi * f_hz * t_s + rng.uniform(0, 2 * np.pi))

    def gains(self, t_s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Exposure gain at times ``t_s`` (ones when off)."""
        if not self.exposure_drift:
            return np.ones_like(t_s, dtype=float)
        period_s = max(float(t_s[-1] - t_s[0]) if len(t_s) > 1 else 1.0, 1e-6) * rng.uniform(1.0, 2.0)
        return 1.0 + self.exposure_drift * np.sin(2 * np.pi * t_s / period_s + rng.uniform(0, 2 * np.pi))

    def degrade(self, image: np.ndarray, gain: float, blur_px: float, rng: np.random.Generator) -> np.ndarray:
        """Apply exposure gain, motion blur, noise and JPEG to one RGB uint8 frame."""
        if gain == 1.0 and blur_px < 1.0 and not self.noise_sigma and not self.jpeg_quality:
            return image
        import cv2

        img = image.astype(np.float32)
        if gain != 1.0:
            img *= gain
        if blur_px >= 1.0:
            k = int(round(blur_px))
            img = cv2.blur(img, (k, 1), borderType=cv2.BORDER_REFLECT)
        if self.noise_sigma:
            img += rng.normal(0.0, self.noise_sigma, size=img.shape).astype(np.float32)
        out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
        if self.jpeg_quality:
            ok, buf = cv2.imencode(".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(self.jpeg_quality)])
            out = np.ascontiguousarray(cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1])
        return out


@dataclass
class RoutePlan:
    """A route's nominal poses (before realism): metres, degrees, seconds."""

    kind: str
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    heading_deg: np.ndarray


@dataclass
class RecordingPlan:
    """Where every sequence of a recording is taken (world frame)."""

    centre_m: tuple[float, float]
    height_m: float
    places: list[tuple[str, float, float]]
    spacing_m: float
    translation: list[tuple[str, float, float]]
    translation_spacing_m: float
    routes: list[RoutePlan] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def grid_places(n: int | tuple[int, int], spacing_m: float, centre_m: tuple[float, float],
                prefix: str) -> list[tuple[str, float, float]]:
    """An n × n grid (or nx × ny for ``n = (nx, ny)``) centred on ``centre_m``: (name, x, y),
    row-major from the smallest y, names ``{prefix}{row}{col}`` (two digits each)."""
    nx, ny = (n, n) if np.ndim(n) == 0 else n
    offs_x = (np.arange(nx) - (nx - 1) / 2.0) * spacing_m
    offs_y = (np.arange(ny) - (ny - 1) / 2.0) * spacing_m
    out = []
    for r, dy in enumerate(offs_y):
        for c, dx in enumerate(offs_x):
            out.append((f"{prefix}{r:02d}{c:02d}", float(centre_m[0] + dx), float(centre_m[1] + dy)))
    return out


def rotation_headings_deg(n: int, start_deg: float = 0.0) -> np.ndarray:
    """Headings of a full turn of ``n`` frames: ``start + k·360/n``, wrapped to [0, 360)."""
    return np.mod(start_deg + np.arange(n) * (360.0 / n), 360.0)


def _free_extent(world) -> tuple[tuple[float, float], float, float]:
    """Centre of the layout and the free width along x and y around it (metres).

    The centre is a panorama room's capture point (where its parallax is exact),
    else the middle of ``world.bounds()``, else the origin (unbounded world)."""
    b = world.bounds()
    cap = world.capture_m
    if b is None:
        c = (0.0, 0.0) if cap is None else tuple(float(v) for v in np.asarray(cap, dtype=float).reshape(3)[:2])
        return c, np.inf, np.inf
    xmin, xmax, ymin, ymax = (float(v) for v in b)
    if cap is not None:
        cx, cy = (float(v) for v in np.asarray(cap, dtype=float).reshape(3)[:2])
    else:
        cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
    wx = 2 * min(cx - xmin, xmax - cx) - 2 * _MARGIN_M
    wy = 2 * min(cy - ymin, ymax - cy) - 2 * _MARGIN_M
    return (cx, cy), wx, wy


def _route(kind: str, layout: CyberzooLayout, centre: tuple[float, float], wx: float, wy: float,
           stream: int, notes: list[str]) -> RoutePlan:
    from famcli.routes import make_route

    step_m = layout.route_speed_m_s / layout.fps
    length_m = 4.0 if layout.route_length_m is None else float(layout.route_length_m)

    def make(length: float):
        # Turns every quarter of the route (at most every 2 m, routes.py's default), so a short
        # arena-sized route still has three turns.
        r = make_route(kind, length_m=length, spacing_m=step_m, start_m=(0.0, 0.0), heading_deg=0.0,
                       turn_sigma_deg=layout.turn_sigma_deg, turn_every_m=min(2.0, length / 4),
                       seed=int(layout.seed) * 1000 + stream)
        return (np.asarray(r.x_m, float), np.asarray(r.y_m, float), np.asarray(r.heading_deg, float),
                np.asarray(r.distance_m, float))

    x, y, hd, s = make(length_m)
    fit = max(np.ptp(x) / wx if wx > 0 else np.inf, np.ptp(y) / wy if wy > 0 else np.inf)
    if fit > 1 and layout.route_length_m is None:
        # The default length shrinks to fit a small world (the shape scales with the length).
        length_m = float(np.floor(length_m / fit * 0.98 * 100) / 100)
        if length_m <= step_m:
            raise InputError(f"the world is too small for a {kind} route ({wx:.2f} × {wy:.2f} m free)")
        notes.append(f"the default 4 m {kind} route does not fit this world: it is {length_m:.2f} m long")
        x, y, hd, s = make(length_m)
    elif fit > 1:
        raise ParameterError("route_length_m", f"the {kind} route ({np.ptp(x):.1f} × {np.ptp(y):.1f} m) does not fit "
                                               f"inside the world ({wx:.1f} × {wy:.1f} m free); use a shorter "
                                               "route_length_m")
    # Centre the route's bounding box on the arena, so every kind fits the same room.
    x = x - (x.min() + x.max()) / 2 + centre[0]
    y = y - (y.min() + y.max()) / 2 + centre[1]
    t = (s - s[0]) / layout.route_speed_m_s  # time along the path (arc length for the half circle)
    return RoutePlan(kind, t, x, y, np.mod(hd, 360.0))


def _check_grid_fits(param: str, n: int | tuple[int, int], spacing_m: float, free_m: float | tuple[float, float]) -> None:
    """Refuse an explicit spacing whose n × n (nx × ny) grid is wider than the free space (``param`` names it)."""
    nx, ny = (n, n) if np.ndim(n) == 0 else n
    fx, fy = (free_m, free_m) if np.ndim(free_m) == 0 else free_m
    # the axis that allows the smaller spacing decides
    most = min((f / (k - 1), k, f) for k, f in ((nx, fx), (ny, fy)) if k > 1) if max(nx, ny) > 1 else None
    if most is not None and spacing_m > most[0]:
        _, k, free = most
        raise ParameterError(param, f"a {nx}×{ny} grid at {param} {spacing_m:g} spans {(k - 1) * spacing_m:.2f} m but "
                                    f"the world has {free:.2f} m free; use a {param} of at most {most[0]:.2f}")


def plan_recording(world, layout: CyberzooLayout) -> RecordingPlan:
    """Place the rotation grid, the translation grid and the routes inside ``world``.

    Grids and routes are centred on a panorama room's capture point, else on
    the middle of ``world.bounds()`` (the origin if the world has no bounds),
    and kept 0.25 m inside its walls.

    Raises
    ------
    InputError
        An explicit ``spacing_m`` (or a route) that does not fit the world.
    """
    centre, wx, wy = _free_extent(world)
    if min(wx, wy) <= 0:  # no "-0.50 × -0.50 m free": the walls are closer than the margin itself
        xmin, xmax, ymin, ymax = (float(v) for v in world.bounds())
        wall = min(centre[0] - xmin, xmax - centre[0], centre[1] - ymin, ymax - centre[1])
        where = "the panorama's capture point" if world.capture_m is not None else "the middle of the world"
        raise InputError(f"the world is too small: the recording is centred on {where} ({centre[0]:g}, "
                         f"{centre[1]:g} m), {max(wall, 0.0):.2f} m from the nearest wall, and famcli keeps poses "
                         f"{_MARGIN_M:g} m inside the walls; "
                         + ("use a larger room box, or a capture point farther from its walls"
                            if world.capture_m is not None else "use a larger world"))
    free = min(wx, wy)
    notes: list[str] = []
    nx, ny = n = layout.grid_xy
    if layout.spacing_m is None:
        spacing = 1.0
        # a square grid fits the smaller free width; a rectangular one each width along its own axis
        fx, fy = (free, free) if nx == ny else (wx, wy)
        fits = min([f / (k - 1) for k, f in ((nx, fx), (ny, fy)) if k > 1] or [np.inf])
        if spacing > fits:
            spacing = float(np.floor(fits * 100) / 100)
            free_text = f"{free:.2f}" if nx == ny else f"{wx:.2f} × {wy:.2f}"
            if spacing <= 0:
                raise InputError(f"the world is too small for a {nx}×{ny} grid ({free_text} m free)")
            notes.append(f"the default 1 m spacing does not fit this world ({free_text} m free): "
                         f"rotation places are {spacing:.2f} m apart")
    else:
        spacing = float(layout.spacing_m)
        _check_grid_fits("spacing_m", n, spacing, free if nx == ny else (wx, wy))
    tnx, tny = tn = layout.translation_grid_xy
    extent = (min(nx, ny) - 1) * spacing
    if layout.translation_spacing_m is None:
        tspacing = extent / (min(tn) - 1) if min(tn) > 1 and extent > 0 else spacing
    else:
        tspacing = float(layout.translation_spacing_m)
        _check_grid_fits("translation_spacing_m", tn, tspacing, free if tnx == tny else (wx, wy))
    height = camera_height_m(world) if layout.height_m is None else float(layout.height_m)
    routes = [_route(kind, layout, centre, wx, wy, i, notes) for i, kind in enumerate(layout.routes)]
    return RecordingPlan(
        centre_m=(float(centre[0]), float(centre[1])), height_m=float(height),
        places=grid_places(n, spacing, centre, "p"), spacing_m=spacing,
        translation=grid_places(tn, tspacing, centre, "t"), translation_spacing_m=float(tspacing),
        routes=routes, notes=notes,
    )
