"""Shared geometry for box-shaped worlds: rays leaving an axis-aligned box, vertical cylinders.

All functions are vectorised over rays (no Python loop per ray). Boxes are
``(xmin, xmax, ymin, ymax, zmin, zmax)`` in metres (REP-103: x forward, y left,
z up). Face ids::

    0: x = xmin   1: x = xmax   2: y = ymin   3: y = ymax   4: z = zmin (floor)   5: z = zmax (ceiling)

A ray ``o + t d`` from a point inside the box leaves it through exactly one
face (ties at edges go to the lowest axis); its exit distance is

    t_exit = min over axes a of (b_a - o_a) / d_a,  b_a = max_a if d_a > 0 else min_a

(an axis with ``d_a = 0`` never limits the ray).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any, Callable, Hashable, Sequence

import numpy as np

from famcli.camera import Camera, camera_rays, rotation_matrix
from famcli.infra.errors import InputError

__all__ = [
    "BoxRoomWorld",
    "FACE_NAMES",
    "as_box",
    "inside_box",
    "check_inside",
    "ray_box_exit",
    "ray_box_exit_planar",
    "ray_vertical_cylinder",
    "ray_vertical_cylinder_planar",
    "pose_rays",
    "RemapCache",
]

FACE_NAMES: tuple[str, ...] = ("x-", "x+", "y-", "y+", "floor", "ceiling")


def as_box(box_m: Sequence[float]) -> np.ndarray:
    """Validate a box ``(xmin, xmax, ymin, ymax, zmin, zmax)`` and return it as float64 (6,)."""
    b = np.asarray(box_m, dtype=np.float64).reshape(-1)
    if b.shape != (6,) or not np.all(np.isfinite(b)):
        raise InputError(f"a room box needs six finite numbers xmin, xmax, ymin, ymax, zmin, zmax, got {list(box_m)!r}")
    if not (b[0] < b[1] and b[2] < b[3] and b[4] < b[5]):
        raise InputError(f"room box {b.tolist()} is empty: each minimum must be below its maximum")
    return b


def inside_box(point_m: Sequence[float], box_m: Sequence[float], tol_m: float = 0.0) -> bool:
    """Whether a point lies inside (or within ``tol_m`` of) a box."""
    p = np.asarray(point_m, dtype=np.float64)
    b = np.asarray(box_m, dtype=np.float64)
    return bool(np.all(p >= b[0::2] - tol_m) and np.all(p <= b[1::2] + tol_m))


def check_inside(point_m: Sequence[float], box_m: Sequence[float], what: str = "pose") -> None:
    """Raise :class:`InputError` naming the point and the box when the point is outside."""
    if not inside_box(point_m, box_m):
        p = ", ".join(f"{v:g}" for v in np.asarray(point_m, dtype=float))
        b = np.asarray(box_m, dtype=float)
        raise InputError(
            f"{what} ({p}) m is outside the room box x [{b[0]:g}, {b[1]:g}], y [{b[2]:g}, {b[3]:g}], "
            f"z [{b[4]:g}, {b[5]:g}] m"
        )


def ray_box_exit(
    origin_m: Sequence[float], directions: np.ndarray, box_m: Sequence[float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where rays from a point inside an axis-aligned box leave it.

    Parameters
    ----------
    origin_m : (3,) array_like
        Ray origin in metres; must lie inside the box (on a face is allowed).
    directions : (..., 3) ndarray
        Ray directions (need not be unit length; distances are then in units of
        the direction's length). float32 input is kept float32 (faster).
    box_m : (6,) array_like
        ``(xmin, xmax, ymin, ymax, zmin, zmax)`` in metres.

    Returns
    -------
    distance_m : (...,) ndarray
        Ray parameter t of the exit point (metres for unit directions).
    face : (...,) ndarray of int8
        Face id (see module docstring).
    hit_m : (..., 3) ndarray
        The exit points ``origin + t * direction`` (on the face up to rounding).
    """
    d = np.asarray(directions)
    if d.dtype != np.float32:
        d = d.astype(np.float64, copy=False)
    shape = d.shape[:-1]
    flat = d.reshape(-1, 3)
    t, face, hx, hy, hz = ray_box_exit_planar(origin_m, flat[:, 0], flat[:, 1], flat[:, 2], box_m, faces=True)
    hit = np.stack([hx, hy, hz], axis=-1).reshape(shape + (3,))
    return t.reshape(shape), face.reshape(shape), hit


def ray_box_exit_planar(
    origin_m: Sequence[float],
    dx: np.ndarray,
    dy: np.ndarray,
    dz: np.ndarray,
    box_m: Sequence[float],
    faces: bool = True,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`ray_box_exit` on direction components given as separate 1-D arrays (the fast path).

    Returns ``(distance_m, face or None, hit_x_m, hit_y_m, hit_z_m)``; the face
    ids are only computed with ``faces=True``.
    """
    o = np.asarray(origin_m, dtype=np.float64)
    b = np.asarray(box_m, dtype=np.float64)
    check_inside(o, b, what="ray origin")
    dt = dx.dtype if dx.dtype == np.float32 else np.dtype(np.float64)
    comps = tuple(np.asarray(c, dtype=dt) for c in (dx, dy, dz))
    ts = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for a in range(3):
            # From inside, one face of the pair is behind (t <= 0) and one ahead: the exit
            # is the larger t. d = 0 gives -inf/+inf (or NaN for an origin on the face),
            # and fmax ignores NaN, so such an axis never limits the ray.
            inv = np.reciprocal(comps[a])
            t_lo = inv * dt.type(b[2 * a] - o[a])
            t_hi = np.multiply(inv, dt.type(b[2 * a + 1] - o[a]), out=inv)
            ts.append(np.fmax(t_lo, t_hi, out=t_lo))
    t = np.minimum(ts[0], ts[1])
    np.minimum(t, ts[2], out=t)
    hits = [np.multiply(t, comps[a], out=np.empty_like(t)) for a in range(3)]
    for a in range(3):
        hits[a] += dt.type(o[a])
    face = None
    if faces:
        is_x = t == ts[0]
        is_y = t == ts[1]
        face = np.where(is_x, (comps[0] > 0).view(np.int8),
                        np.where(is_y, 2 + (comps[1] > 0).view(np.int8), 4 + (comps[2] > 0).view(np.int8)))
    return t, face, hits[0], hits[1], hits[2]


def ray_vertical_cylinder(
    origin_m: Sequence[float],
    directions: np.ndarray,
    centre_xy_m: Sequence[float],
    radius_m: float,
    z_range_m: Sequence[float],
) -> tuple[np.ndarray, np.ndarray]:
    """First hit of rays with the side of a vertical cylinder (a pole) seen from outside.

    Solves ``|(o + t d)_xy - c|^2 = r^2`` for the smaller root ``t`` and keeps hits
    whose height lies in ``z_range_m``.

    Returns
    -------
    distance_m : (...,) ndarray
        t of the hit, ``inf`` where the ray misses (or the pole is behind it, or
        the origin is inside the pole).
    azimuth_rad : (...,) ndarray
        Angle of the hit point around the pole axis, counter-clockwise from +x,
        in [-pi, pi] (NaN where missed); for texturing.
    """
    d = np.asarray(directions)
    if d.dtype != np.float32:
        d = d.astype(np.float64, copy=False)
    t = ray_vertical_cylinder_planar(origin_m, d[..., 0], d[..., 1], d[..., 2], centre_xy_m, radius_m, z_range_m)
    hit = np.isfinite(t)
    az = np.full(t.shape, np.nan, dtype=t.dtype)
    o = np.asarray(origin_m, dtype=np.float64)
    az[hit] = np.arctan2(o[1] - centre_xy_m[1] + t[hit] * d[..., 1][hit], o[0] - centre_xy_m[0] + t[hit] * d[..., 0][hit])
    return t, az


def ray_vertical_cylinder_planar(
    origin_m: Sequence[float],
    dx: np.ndarray,
    dy: np.ndarray,
    dz: np.ndarray,
    centre_xy_m: Sequence[float],
    radius_m: float,
    z_range_m: Sequence[float],
) -> np.ndarray:
    """:func:`ray_vertical_cylinder`'s distances for planar direction components (``inf`` = miss)."""
    dt = dx.dtype if dx.dtype == np.float32 else np.dtype(np.float64)
    o = np.asarray(origin_m, dtype=np.float64)
    px, py = o[0] - centre_xy_m[0], o[1] - centre_xy_m[1]
    c = px * px + py * py - radius_m * radius_m
    if c <= 0:  # origin inside the pole: nothing sensible to see
        return np.full(dx.shape, np.inf, dtype=dt)
    px, py = dt.type(px), dt.type(py)
    bh = dx * px + dy * py  # half of b; the pole is ahead only where bh < 0
    a = dx * dx + dy * dy
    disc = bh * bh - a * dt.type(c)
    out = np.full(dx.shape, np.inf, dtype=dt)
    cand = np.flatnonzero((disc >= 0) & (bh < 0))  # the few rays that can meet the pole
    if cand.size:
        t = (-bh[cand] - np.sqrt(disc[cand])) / a[cand]
        z = dt.type(o[2]) + t * dz[cand]
        ok = (t > 0) & (z >= z_range_m[0]) & (z <= z_range_m[1])
        out[cand[ok]] = t[ok]
    return out


_RAYS32: dict[tuple[int, int, float], np.ndarray] = {}


def pose_rays(camera: Camera, heading_deg: float, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> np.ndarray:
    """World-frame unit rays of a camera pose, planar: float32 array (3, h*w) of x, y, z components.

    The same directions as :func:`famcli.camera.world_rays` (row-major pixels),
    laid out per component for contiguous, BLAS-free arithmetic (a 3x3 product
    done with element-wise multiply-adds, which does not fight other processes
    for BLAS threads). The camera's ray table is cached.
    """
    key = (camera.width, camera.height, float(camera.hfov_deg))
    base = _RAYS32.get(key)
    if base is None:
        base = np.ascontiguousarray(camera_rays(camera).reshape(-1, 3).T, dtype=np.float32)
        if len(_RAYS32) > 32:
            _RAYS32.clear()
        _RAYS32[key] = base
    rot = rotation_matrix(np.radians(heading_deg), np.radians(pitch_deg), np.radians(roll_deg)).astype(np.float32)
    out = np.empty_like(base)
    for i in range(3):
        np.multiply(base[0], rot[i, 0], out=out[i])
        out[i] += base[1] * rot[i, 1]
        out[i] += base[2] * rot[i, 2]
    return out


class RemapCache:
    """A small least-recently-used cache of remap tables keyed by camera and pose.

    Parameters
    ----------
    maxsize : int
        Entries kept; 0 disables caching. A 320x240 table pair is 0.6 MB.
    """

    def __init__(self, maxsize: int = 64):
        self.maxsize = int(maxsize)
        self._data: OrderedDict[Hashable, Any] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(camera: Camera, *pose: float) -> tuple:
        # Rounded to 1e-9 m / deg so that float noise in a pose does not defeat the cache.
        return (camera.width, camera.height, float(camera.hfov_deg)) + tuple(round(float(p), 9) for p in pose)

    def get(self, key: Hashable, compute: Callable[[], Any]) -> Any:
        """The cached value for ``key``, computing (and storing) it on a miss."""
        if key in self._data:
            self._data.move_to_end(key)
            self.hits += 1
            return self._data[key]
        self.misses += 1
        value = compute()
        if self.maxsize > 0:
            self._data[key] = value
            while len(self._data) > self.maxsize:
                self._data.popitem(last=False)
        return value

    def clear(self) -> None:
        self._data.clear()

    def __len__(self) -> int:
        return len(self._data)


class BoxRoomWorld:
    """Mixin for worlds inside an axis-aligned room box (``room_box_m``, ``outside``, ``_maps``).

    A subclass provides ``_compute_maps(position, heading_deg, pitch_deg, camera)``;
    this gives it pose checking (error or clamp outside the box) and cached remap tables.
    """

    def _position(self, x: float, y: float, z: float) -> np.ndarray:
        p = np.array([x, y, z], dtype=np.float64)
        if inside_box(p, self.room_box_m):
            return p
        if self.outside == "clamp":
            return np.clip(p, self.room_box_m[0::2], self.room_box_m[1::2])
        check_inside(p, self.room_box_m)  # raises: the pose is outside the room
        return p

    def maps(self, x: float, y: float, z: float, heading_deg: float, camera, pitch_deg: float = 0.0):
        """The ``cv2.remap`` tables (map_x, map_y float32, camera-sized) for a pose, cached."""
        p = self._position(x, y, z)
        key = RemapCache.key(camera, *p, heading_deg, pitch_deg)
        return self._maps.get(key, lambda: self._compute_maps(p, heading_deg, pitch_deg, camera))

