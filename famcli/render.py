"""Turn a World into a Cyberzoo-style *recording*: videos, a still grid and bags.

The thesis validated its simulations in the TU Delft Cyberzoo with 25
rotation-on-the-spot videos on a 5 × 5 m grid, a 7 × 7 grid of stills at one
heading (49 places) and routes (van Dalen 2016, §VI, Table III, Figs. 16–20).
:func:`render_recording` renders the same kinds of files from any
:class:`~famcli.worlds.base.World`, so that everything downstream runs through
the same ``famcli extract`` path a user's own recording takes:

``OUT/rotation/<place>.mp4``
    One full turn per place, ``n`` frames at headings
    ``start + k · 360°/n`` (k = 0 … n−1, counter-clockwise), MPEG-4 (mp4v)
    through ``cv2.VideoWriter``.
``OUT/rotation/placements.csv``
    ``video, place, x, y, z, start_heading_deg`` — the format of
    ``famcli extract video --rotation --placements``.
``OUT/rotation/truth.csv``
    The pose of every rendered frame (with realism jitter, if any).
``OUT/translation/``
    A famcli dataset (docs/architecture.md §3) of stills at one heading on a grid.
``OUT/routes/<kind>/``
    ROS 2 bags (``<kind>.bag`` for ROS 1) with ``sensor_msgs/Image`` on
    ``/camera/image`` and ``geometry_msgs/PoseStamped`` on ``/pose``.
``OUT/README.md``, ``OUT/run.json``

Realism (all off by default; seeded per sequence so runs repeat exactly):
camera height wobble ``z + a·sin(2π f t + φ)``; yaw-rate jitter (per-frame
heading increments ``Δ + σ·N(0,1)`` rescaled to one full turn); exposure drift
(gain ``1 + e·sin(2π t / T + φ)`` over a sequence); Gaussian sensor noise (σ in
8-bit levels); horizontal motion blur over a fraction of the pixels swept per
frame (``f_px · Δψ``); and a JPEG round trip at a given quality.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from famcli.camera import Camera
from famcli.infra.errors import InputError, ParameterError
from famcli.infra.provenance import jsonable
from famcli.routes import ROUTE_KINDS
from famcli.worlds.base import camera_height_m

__all__ = [
    "CyberzooLayout",
    "Realism",
    "RoutePlan",
    "RecordingPlan",
    "grid_places",
    "plan_recording",
    "rotation_headings_deg",
    "render_recording",
]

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


# -- writers ----------------------------------------------------------------------------


class _VideoSink:
    """An mp4v ``cv2.VideoWriter`` that fails loudly instead of writing nothing."""

    def __init__(self, path: Path, fps: float, camera: Camera):
        import cv2

        self.path = path
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), float(fps),
                                      (camera.width, camera.height))
        if not self.writer.isOpened():
            raise InputError(f"OpenCV cannot write an mp4v video at {camera.width}x{camera.height}: {path}")

    def write(self, rgb: np.ndarray) -> None:
        self.writer.write(np.ascontiguousarray(rgb[..., ::-1]))

    def close(self) -> None:
        self.writer.release()


def _blur_px(camera: Camera, heading_deg: np.ndarray, fraction: float) -> np.ndarray:
    """Horizontal pixels swept during the exposure: fraction · f_px · |Δψ| (rad)."""
    if not fraction or len(heading_deg) < 2:
        return np.zeros(len(heading_deg))
    d = np.abs((np.diff(heading_deg) + 180.0) % 360.0 - 180.0)
    d = np.concatenate([d[:1], d])
    return fraction * camera.focal_px * np.deg2rad(d)


def _turn_headings(layout: CyberzooLayout, realism: Realism, rng: np.random.Generator) -> np.ndarray:
    n = layout.headings
    step = 360.0 / n
    if not realism.yaw_jitter_deg:
        return rotation_headings_deg(n, layout.start_heading_deg)
    inc = np.maximum(step + realism.yaw_jitter_deg * rng.standard_normal(n), 0.1 * step)
    inc *= 360.0 / inc.sum()  # the turn still closes: n increments make 360°
    cum = np.concatenate([[0.0], np.cumsum(inc[:-1])])
    return np.mod(layout.start_heading_deg + cum, 360.0)


def _readme(world_spec: str, layout: CyberzooLayout, plan: RecordingPlan, camera: Camera, ros1: bool) -> str:
    pose_opt = " --pose-topic /pose"
    size = f"{camera.width}x{camera.height}"
    lines = [
        f"# Rendered recording of `{world_spec}`",
        "",
        "Written by `famcli datasets render` (a Cyberzoo-style layout after van Dalen 2016, §VI).",
        f"Camera {size} px, {camera.hfov_deg:g}° horizontal field of view, height {plan.height_m:g} m"
        + (f"; every frame rendered at {layout.supersample}× that size and area-averaged to it." if layout.supersample > 1
           else "."),
        "Coordinates: REP-103 (x forward/east, y left/north, z up, metres); headings counter-clockwise from +x.",
        "",
        "## Contents",
        "",
        (f"- `rotation/`: {len(plan.places)} MP4 videos (mp4v), one full counter-clockwise turn per place, "
         f"{layout.headings} frames at headings start + k·360/{layout.headings}; places {plan.spacing_m:g} m apart; "
         "`placements.csv` (video, place, x, y, z, start_heading_deg); `truth.csv` (the pose of every frame)."
         if layout.turns == "videos" else
         f"- `rotation/`: a famcli dataset of {len(plan.places)} turns (usable as it is), one full counter-clockwise "
         f"turn per place, {layout.headings} frames labelled with place, position and heading start + "
         f"k·360/{layout.headings}; places {plan.spacing_m:g} m apart; `places.csv` (place, x, y, z, "
         "start_heading_deg); `truth.csv` (the pose of every frame)."),
        f"- `translation/`: a famcli dataset of {len(plan.translation)} stills at heading "
        f"{layout.translation_heading_deg:g}° on a {layout.translation_grid_xy[0]}×{layout.translation_grid_xy[1]} grid "
        f"{plan.translation_spacing_m:g} m apart (usable as it is).",
        f"- `routes/`: {'ROS 1 bags' if ros1 else 'ROS 2 bags'} "
        f"({', '.join(r.kind for r in plan.routes) or 'none'}), `sensor_msgs/Image` rgb8 on `/camera/image` and "
        "`geometry_msgs/PoseStamped` on `/pose`.",
        "",
        "## Extract it" if layout.turns == "videos" else "## Extract the routes (the turns and stills are datasets)",
        "",
        "```",
        (f"famcli extract video rotation/*.mp4 -o arena --rotation --placements rotation/placements.csv "
         f"--hfov {camera.hfov_deg:g}" if layout.turns == "videos" else "famcli datasets info rotation"),
        "famcli datasets info translation",
    ]
    for r in plan.routes:
        bag = f"routes/{r.kind}.bag" if ros1 else f"routes/{r.kind}"
        lines.append(f"famcli extract bag {bag} -o route-{r.kind} --topic /camera/image{pose_opt}")
    lines += ["```", ""]
    if plan.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in plan.notes] + [""]
    return "\n".join(lines)


#: (part of the recording, label, frame) of the frames shown in preview.png.
_Preview = list[tuple[str, str, np.ndarray]]


def _frame(world, x: float, y: float, z: float, heading_deg: float, camera: Camera, supersample: int) -> np.ndarray:
    """One view of ``world``, rendered at ``supersample``× its size and area-averaged down (1: directly)."""
    if supersample == 1:
        return world.view(x, y, z, heading_deg, camera)
    import cv2

    big = Camera(camera.width * supersample, camera.height * supersample, camera.hfov_deg)
    return cv2.resize(world.view(x, y, z, heading_deg, big), (camera.width, camera.height), interpolation=cv2.INTER_AREA)


@dataclass
class _Turn:
    """One place's rendered turn: the frames it showed for the preview, and its truth rows."""

    truth_rows: list[str]
    shown: list[tuple[str, str, np.ndarray]]


def _render_turns(places: list[tuple], world, camera: Camera, layout: CyberzooLayout, realism: Realism,
                  height_m: float, folder: Path) -> list[_Turn]:
    """Render the turns of ``places`` ((index, name, x, y, frame names or None, shown?) each).

    A place with frame names writes its frames as images (into ``folder``, a dataset being written),
    one without writes ``folder/<name>.mp4``. Each place seeds its own realism: the frames do not
    depend on which worker renders which place.
    """
    from famcli.dataset import write_image

    turns = []
    t_frame = np.arange(layout.headings) / layout.fps
    for i, name, x, y, frame_names, show in places:
        rng = realism.rng(i)
        hd = _turn_headings(layout, realism, rng)
        z = height_m + realism.height_wobble_m(t_frame, rng)
        gains = realism.gains(t_frame, rng)
        blur = _blur_px(camera, hd, realism.motion_blur)
        shown_at = set(np.linspace(0, layout.headings, 5, endpoint=False).astype(int)) if show else set()
        turn = _Turn([], [])
        sink = _VideoSink(folder / f"{name}.mp4", layout.fps, camera) if frame_names is None else None
        try:
            for k in range(layout.headings):
                img = realism.degrade(_frame(world, x, y, float(z[k]), float(hd[k]), camera, layout.supersample),
                                      float(gains[k]), float(blur[k]), rng)
                if sink is not None:
                    sink.write(img)
                else:
                    write_image(folder / frame_names[k], img)
                if k in shown_at:
                    turn.shown.append(("rotation", f"{name} {hd[k]:.0f}°", img))
                turn.truth_rows.append(f"{f'{name}.mp4' if sink is not None else name},{k},{t_frame[k]:.6f},"
                                       f"{x:.6f},{y:.6f},{z[k]:.6f},{hd[k]:.6f}")
        finally:
            if sink is not None:
                sink.close()
        turns.append(turn)
    return turns


#: Places per task when turns are rendered in worker processes (few tasks: each ships the world).
_PLACES_PER_TASK = 8


def _render_rotation(folder: Path, world, camera: Camera, layout: CyberzooLayout, realism: Realism,
                     plan: RecordingPlan, tick, preview: _Preview, n_jobs: int = 1, world_spec: str = "") -> None:
    """The turns: one MP4 per place with placements.csv (as extract video reads it), or one dataset; and truth.csv.

    ``n_jobs`` worker processes render places side by side; the frames are the same for any ``n_jobs``.
    """
    import contextlib

    from famcli.dataset import DatasetWriter
    from famcli.infra.limits import worker_count

    videos = layout.turns == "videos"
    centre_i = len(plan.places) // 2
    nominal = rotation_headings_deg(layout.headings, layout.start_heading_deg)
    t_frame = np.arange(layout.headings) / layout.fps
    truth_rows = [f"{'video' if videos else 'place'},frame,t,x,y,z,heading_deg"]
    place_rows = ["video,place,x,y,z,start_heading_deg"] if videos else ["place,x,y,z,start_heading_deg"]
    if videos:
        folder.mkdir()
    writer = contextlib.nullcontext() if videos else DatasetWriter(
        folder, name="rotation", camera=camera, source={"rendered": world_spec, "layout": "cyberzoo", "turns": "dataset"},
        description=f"rotation turns rendered from {world_spec}")
    with writer as w:
        target = folder if videos else w.tmp
        places = [(i, name, x, y, None if videos else [w.frame_name(f"{name}_{k:06d}") for k in range(layout.headings)],
                   i == centre_i) for i, (name, x, y) in enumerate(plan.places)]
        tasks = [places[a:a + _PLACES_PER_TASK] for a in range(0, len(places), _PLACES_PER_TASK)]
        args = (world, camera, layout, realism, plan.height_m, target)
        jobs = worker_count(n_jobs, len(tasks))
        if jobs > 1:
            from joblib import Parallel, delayed

            done = Parallel(n_jobs=jobs, return_as="generator")(delayed(_render_turns)(t, *args) for t in tasks)
        else:
            done = (_render_turns(t, *args) for t in tasks)
        for task, turns in zip(tasks, done):
            for (i, name, x, y, frame_names, _), turn in zip(task, turns):
                # A dataset labels each frame with the turn's nominal heading, as extract video --rotation
                # would; a jittered turn (realism) misses it, and truth.csv keeps where it really looked.
                for k, rel in enumerate(frame_names or ()):
                    w.add_row(rel, sequence=name, index=k, t=float(t_frame[k]), x=x, y=y, z=plan.height_m,
                              heading_deg=float(nominal[k]), pitch_deg=0.0, roll_deg=0.0, place=name)
                preview.extend(turn.shown)
                truth_rows.extend(turn.truth_rows)
                place_rows.append((f"{name}.mp4," if videos else "") +
                                  f"{name},{x:.6f},{y:.6f},{plan.height_m:.6f},{layout.start_heading_deg:g}")
                for _ in range(layout.headings):
                    tick()
        listing = target / ("placements.csv" if videos else "places.csv")
        listing.write_text("\n".join(place_rows) + "\n")
        (target / "truth.csv").write_text("\n".join(truth_rows) + "\n")


def _render_translation(folder: Path, world, camera: Camera, layout: CyberzooLayout, realism: Realism,
                        plan: RecordingPlan, world_spec: str, tick, preview: _Preview) -> None:
    """The translation stills, written directly as a dataset."""
    from famcli.dataset import DatasetWriter

    rng = realism.rng(10_000)
    with DatasetWriter(folder, name="translation", camera=camera, source={"rendered": world_spec, "layout": "cyberzoo"},
                       description=f"translation grid rendered from {world_spec}") as w:
        for j, (name, x, y) in enumerate(plan.translation):
            z = plan.height_m + (realism.wobble_m * rng.uniform(-1, 1) if realism.wobble_m else 0.0)
            gain = float(realism.gains(np.array([0.0, 1.0]), rng)[0]) if realism.exposure_drift else 1.0
            img = realism.degrade(_frame(world, x, y, z, layout.translation_heading_deg, camera, layout.supersample),
                                  gain, 0.0, rng)
            if j in (0, len(plan.translation) // 2, len(plan.translation) - 1):
                preview.append(("translation", f"{name} ({x:.1f}, {y:.1f})", img))
            w.add(img, stem=name, sequence="translation", index=j, t=0.0, x=x, y=y, z=z,
                  heading_deg=layout.translation_heading_deg, pitch_deg=0.0, roll_deg=0.0, place=name)
            tick()


def _render_route(routes_dir: Path, r: RoutePlan, stream: int, world, camera: Camera, realism: Realism,
                  plan: RecordingPlan, ros1: bool, tick, preview: _Preview, supersample: int = 1) -> None:
    """One route as a bag (image and pose topics) and its ``<kind>_truth.csv``."""
    from famcli.sources.bag_writer import write_image_bag

    rng = realism.rng(20_000 + stream)
    hd = r.heading_deg
    if realism.yaw_jitter_deg:
        hd = np.mod(hd + realism.yaw_jitter_deg * rng.standard_normal(len(hd)), 360.0)
    z = plan.height_m + realism.height_wobble_m(r.t_s, rng)
    gains = realism.gains(r.t_s, rng)
    blur = _blur_px(camera, hd, realism.motion_blur)
    n = len(r.t_s)

    def frames() -> Iterator[tuple[float, np.ndarray]]:
        for k in range(n):
            img = realism.degrade(_frame(world, float(r.x_m[k]), float(r.y_m[k]), float(z[k]), float(hd[k]), camera,
                                         supersample),
                                  float(gains[k]), float(blur[k]), rng)
            if k == n // 2:
                preview.append(("routes", f"{r.kind} {r.t_s[k]:.1f} s", img))
            tick()
            yield float(r.t_s[k]), img

    poses = [(float(r.t_s[k]), float(r.x_m[k]), float(r.y_m[k]), float(z[k]), float(np.deg2rad(hd[k])))
             for k in range(n)]
    bag = routes_dir / (f"{r.kind}.bag" if ros1 else r.kind)
    write_image_bag(bag, frames(), poses, image_topic="/camera/image", pose_topic="/pose",
                    kind="ros1" if ros1 else "ros2-sqlite3")
    with open(routes_dir / f"{r.kind}_truth.csv", "w") as fh:
        fh.write("t,x,y,z,heading_deg\n")
        for k in range(n):
            fh.write(f"{r.t_s[k]:.6f},{r.x_m[k]:.6f},{r.y_m[k]:.6f},{z[k]:.6f},{hd[k]:.6f}\n")


def _write_record(folder: Path, world, world_spec: str, camera: Camera, layout: CyberzooLayout, realism: Realism,
                  summary: dict[str, Any], timings: dict[str, float]) -> None:
    """run.json: the world (and its source file's checksum), the camera, layout, realism and timings."""
    from famcli.infra.provenance import sha256_file, write_run_json

    describe = world.describe()
    inputs: dict[str, Any] = {"world_spec": world_spec, "world": describe}
    src = describe.get("source") if isinstance(describe, dict) else None
    if src and Path(str(src)).is_file():
        inputs["source_sha256"] = sha256_file(src)
    write_run_json(folder, inputs=inputs,
                   parameters={"camera": camera.to_dict(), "layout": jsonable(dataclasses.asdict(layout)),
                               "realism": jsonable(dataclasses.asdict(realism))},
                   timings_s=timings, summary=summary)


def render_recording(
    world,
    out: os.PathLike | str,
    camera: Camera,
    layout: CyberzooLayout | None = None,
    realism: Realism | None = None,
    world_spec: str = "",
    overwrite: bool = False,
    show_progress: bool = True,
    figure_format: str = "png",
    dpi: float = 150,
    n_jobs: int = 1,
) -> dict[str, Any]:
    """Render a Cyberzoo-style recording of ``world`` into the folder ``out``.

    The folder is built beside ``out`` and renamed into place: on any error
    nothing is left behind.

    Parameters
    ----------
    world : World
        Anything with ``view(x, y, z, heading_deg, camera)`` and ``bounds()``.
    out : path
        Output folder (must not exist unless ``overwrite``).
    camera : Camera
        Render size and field of view.
    layout, realism : CyberzooLayout, Realism
        Defaults: the thesis's layout, no realism.
    world_spec : str
        How the world was named (README, run.json).
    figure_format : {"png", "svg", "pdf"}, dpi : float
        The contact sheet ``preview.<format>``'s file format and resolution.
    n_jobs : int
        Worker processes rendering the turns' places side by side (the frames do not depend on it).

    Returns
    -------
    dict
        Summary: counts, timings and the plan (also written to run.json).
    """
    from famcli.infra.atomic import atomic_dir
    from famcli.infra.progress import progress

    layout = layout or CyberzooLayout()
    realism = realism or Realism(seed=layout.seed)
    plan = plan_recording(world, layout)
    ros1 = layout.bag_format == "ros1"
    n_total = len(plan.places) * layout.headings + len(plan.translation) + sum(len(r.t_s) for r in plan.routes)
    timings: dict[str, float] = {}
    preview: _Preview = []
    t0 = time.perf_counter()
    bar = progress(total=n_total, desc="render", unit="frame") if show_progress else None

    def tick() -> None:
        if bar is not None:
            bar.update(1)

    with atomic_dir(out, overwrite=overwrite) as tmp:
        try:
            _render_rotation(tmp / "rotation", world, camera, layout, realism, plan, tick, preview, n_jobs, world_spec)
            timings["rotation"] = time.perf_counter() - t0
            t1 = time.perf_counter()
            _render_translation(tmp / "translation", world, camera, layout, realism, plan, world_spec, tick, preview)
            timings["translation"] = time.perf_counter() - t1
            t2 = time.perf_counter()
            (tmp / "routes").mkdir()
            for i, r in enumerate(plan.routes):
                _render_route(tmp / "routes", r, i, world, camera, realism, plan, ros1, tick, preview, layout.supersample)
            timings["routes"] = time.perf_counter() - t2
        finally:
            if bar is not None:
                bar.close()
        (tmp / "README.md").write_text(_readme(world_spec, layout, plan, camera, ros1))
        _write_preview(tmp / f"preview.{figure_format}", preview, world_spec, dpi)
        timings["total"] = time.perf_counter() - t0
        summary = {
            "world": world_spec,
            "frames": n_total,
            "places": len(plan.places),
            "spacing_m": plan.spacing_m,
            "translation_places": len(plan.translation),
            "translation_spacing_m": plan.translation_spacing_m,
            "centre_m": list(plan.centre_m),
            "height_m": plan.height_m,
            "routes": {r.kind: len(r.t_s) for r in plan.routes},
            "notes": plan.notes,
        }
        _write_record(tmp, world, world_spec, camera, layout, realism, summary, timings)
    return summary


def _write_preview(path: Path, items: list[tuple[str, str, np.ndarray]], title: str, dpi: float = 150) -> None:
    """A contact sheet of rendered frames (one row per part of the recording).

    Drawn on a bare :class:`matplotlib.figure.Figure` (no pyplot): the caller's backend is left alone.
    """
    from matplotlib.figure import Figure

    rows = [r for r in ("rotation", "translation", "routes") if any(it[0] == r for it in items)]
    ncol = max(sum(1 for it in items if it[0] == r) for r in rows)
    h, w = items[0][2].shape[:2]
    fig = Figure(figsize=(ncol * 2.0, len(rows) * 2.0 * h / w + 0.4 * len(rows)))
    axes = fig.subplots(len(rows), ncol, squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ri, r in enumerate(rows):
        for ci, (_, label, img) in enumerate(it for it in items if it[0] == r):
            axes[ri, ci].imshow(img, interpolation="nearest")
            axes[ri, ci].set_title(f"{r}: {label}", fontsize=6)
    fig.suptitle(f"famcli datasets render {title}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi, format=path.suffix.lstrip("."))


