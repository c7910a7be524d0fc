"""Pinhole camera model and equirectangular panorama lookup.

Frames follow REP-103: x forward, y left, z up. A camera at heading ψ (yaw,
counter-clockwise from +x) looks along (cos ψ, sin ψ, 0). Image pixels are
(row, column) with rows down and columns right; OpenCV's remap convention puts
pixel centres at integer coordinates.

Equirectangular panoramas (docs/architecture.md §3): heading 0° at the centre column, heading
increasing towards smaller columns, top row straight up.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from famcli.infra.errors import InputError, ParameterError
from famcli.infra.limits import DEFAULT_SUPERSAMPLE, MAX_SUPERSAMPLE

__all__ = [
    "Camera",
    "ASPECT_TOLERANCE",
    "aspect_change",
    "warn_aspect_change",
    "size_keeping_aspect",
    "rotation_matrix",
    "camera_rays",
    "world_rays",
    "direction_to_equirect",
    "equirect_to_direction",
    "equirect_maps",
    "cut_view",
    "PanoramaCutter",
    "DEFAULT_SUPERSAMPLE",
    "MAX_SUPERSAMPLE",
    "check_supersample",
    "supersampled",
    "check_remap_size",
    "REMAP_MAX_SIDE",
]

# DEFAULT_SUPERSAMPLE and MAX_SUPERSAMPLE live in famcli.infra.limits (the CLI reads them without OpenCV).

#: A resize may change the aspect ratio (width / height) by this much (relative) without a warning.
ASPECT_TOLERANCE = 0.02


def aspect_change(source_wh: tuple[int, int], target_wh: tuple[int, int], tolerance: float = ASPECT_TOLERANCE) -> str | None:
    """A warning's words when resizing ``source_wh`` to ``target_wh`` (pixels) stretches the image, else None.

    The aspect ratios (width / height) must agree within ``tolerance`` (relative).
    """
    (sw, sh), (tw, th) = source_wh, target_wh
    ratio = (tw / th) / (sw / sh)
    if abs(ratio - 1.0) <= tolerance:
        return None
    return (f"resizing {sw}x{sh} frames to {tw}x{th} changes the aspect ratio ({sw / sh:.3g} to {tw / th:.3g}): "
            "the frames are stretched")


def warn_aspect_change(source_wh: tuple[int, int], target_wh: tuple[int, int], where: str = "") -> None:
    """Warn (once per pair of shapes in a run) when resizing ``source_wh`` to ``target_wh`` stretches the image."""
    stretch = aspect_change(source_wh, target_wh)
    if stretch:
        from famcli.infra.progress import warn_once

        key = ("aspect", *(int(v) for v in source_wh), *(int(v) for v in target_wh))
        if where:
            warn_once(key, f"{where}: {stretch}")
        else:
            warn_once(key, stretch)


def size_keeping_aspect(size: tuple[int, int | None], source_wh: tuple[int, int]) -> tuple[int, int]:
    """``size`` (width, height) with a height of None filled in to keep ``source_wh``'s aspect ratio (≥ 1 pixel)."""
    w, h = int(size[0]), size[1]
    if h is None:
        h = max(1, int(round(w * source_wh[1] / source_wh[0])))
    return w, int(h)



@dataclass(frozen=True)
class Camera:
    """A pinhole camera: image size in pixels and horizontal field of view in degrees.

    Square pixels; the principal point is the image centre.
    """

    width: int
    height: int
    hfov_deg: float = 90.0

    def __post_init__(self) -> None:
        # ParameterError is a ValueError too: callers catching that keep working.
        if self.width <= 0 or self.height <= 0:
            raise ParameterError("width", f"camera width and height must be positive, got {self.width}x{self.height}")
        if not 0 < self.hfov_deg < 180:
            raise ParameterError("hfov_deg", f"hfov_deg (the horizontal field of view) must be in (0, 180) degrees, "
                                             f"got {self.hfov_deg:g}")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels."""
        return (self.width / 2.0) / np.tan(np.radians(self.hfov_deg) / 2.0)

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view in degrees."""
        return float(np.degrees(2.0 * np.arctan((self.height / 2.0) / self.focal_px)))

    def column_to_yaw_deg(self, column: float | np.ndarray) -> float | np.ndarray:
        """Yaw offset (degrees, counter-clockwise positive) of the ray through an image column.

        Column ``(width - 1) / 2`` is straight ahead; columns to the left of it
        look left (positive yaw).
        """
        cx = (self.width - 1) / 2.0
        return np.degrees(np.arctan2(cx - np.asarray(column, dtype=float), self.focal_px))

    def yaw_to_column(self, yaw_deg: float | np.ndarray) -> float | np.ndarray:
        """Inverse of :meth:`column_to_yaw_deg`."""
        cx = (self.width - 1) / 2.0
        return cx - self.focal_px * np.tan(np.radians(yaw_deg))

    def to_dict(self) -> dict:
        return {"width": int(self.width), "height": int(self.height), "hfov_deg": float(self.hfov_deg)}

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        return cls(int(d["width"]), int(d["height"]), float(d.get("hfov_deg", 90.0)))


def rotation_matrix(heading_rad: float, pitch_rad: float = 0.0, roll_rad: float = 0.0) -> np.ndarray:
    """Body-to-world rotation R = Rz(heading) · Ry(pitch) · Rx(roll) (REP-103; pitch positive nose down)."""
    ch, sh = np.cos(heading_rad), np.sin(heading_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    rz = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


@lru_cache(maxsize=64)
def _camera_rays_cached(width: int, height: int, hfov_deg: float) -> np.ndarray:
    cam = Camera(width, height, hfov_deg)
    f = cam.focal_px
    cols = np.arange(width, dtype=np.float64) - (width - 1) / 2.0
    rows = np.arange(height, dtype=np.float64) - (height - 1) / 2.0
    u, v = np.meshgrid(cols, rows)
    rays = np.stack([np.full_like(u, f), -u, -v], axis=-1)
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    rays.setflags(write=False)
    return rays


def camera_rays(camera: Camera) -> np.ndarray:
    """Unit ray directions in the camera (body) frame, shape (height, width, 3), read-only, cached."""
    return _camera_rays_cached(camera.width, camera.height, float(camera.hfov_deg))


def world_rays(camera: Camera, heading_deg: float, pitch_deg: float = 0.0, roll_deg: float = 0.0) -> np.ndarray:
    """Unit ray directions in the world frame for a camera pose, shape (height, width, 3)."""
    rot = rotation_matrix(np.radians(heading_deg), np.radians(pitch_deg), np.radians(roll_deg))
    return camera_rays(camera) @ rot.T


def direction_to_equirect(directions: np.ndarray, pano_width: int, pano_height: int) -> tuple[np.ndarray, np.ndarray]:
    """Panorama pixel coordinates (column, row; remap convention) of world directions (..., 3).

    Columns are wrapped to [0, width).
    """
    d = np.asarray(directions, dtype=np.float64)
    azimuth_rad = np.arctan2(d[..., 1], d[..., 0])
    elevation_rad = np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1]))
    col = (pano_width / 2.0 - 0.5) - azimuth_rad * (pano_width / (2 * np.pi))
    row = (0.5 - elevation_rad / np.pi) * pano_height - 0.5
    return np.mod(col, pano_width), row


def equirect_to_direction(col: np.ndarray, row: np.ndarray, pano_width: int, pano_height: int) -> np.ndarray:
    """Unit world directions of panorama pixel coordinates (inverse of :func:`direction_to_equirect`)."""
    azimuth_rad = ((pano_width / 2.0 - 0.5) - np.asarray(col, dtype=np.float64)) * (2 * np.pi / pano_width)
    elevation_rad = (0.5 - (np.asarray(row, dtype=np.float64) + 0.5) / pano_height) * np.pi
    ce = np.cos(elevation_rad)
    return np.stack([ce * np.cos(azimuth_rad), ce * np.sin(azimuth_rad), np.sin(elevation_rad)], axis=-1)


def equirect_maps(
    camera: Camera, pano_width: int, pano_height: int, heading_deg: float = 0.0, pitch_deg: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` tables (float32 map_x, map_y) cutting a pinhole view out of a panorama."""
    col, row = direction_to_equirect(world_rays(camera, heading_deg, pitch_deg), pano_width, pano_height)
    return col.astype(np.float32), row.astype(np.float32)


#: OpenCV's remap takes images and tables of fewer than SHRT_MAX (32767) pixels a side.
REMAP_MAX_SIDE = 32766


def check_remap_size(width: int, height: int, what: str, pad: int = 0) -> None:
    """Refuse an image ``what`` ("a panorama") of ``width`` × ``height`` pixels that ``cv2.remap`` cannot read once
    ``pad`` columns are added: a side above :data:`REMAP_MAX_SIDE`. Raises :class:`InputError` before any copy.
    """
    if width + pad > REMAP_MAX_SIDE or height > REMAP_MAX_SIDE:
        padded = f" ({width + pad} pixels wide once padded for lookups across its seam)" if pad else ""
        raise InputError(f"{what} of {width}x{height} pixels{padded} is too large for OpenCV's remap, which reads "
                         f"images of at most {REMAP_MAX_SIDE} pixels a side (SHRT_MAX): downscale it")


def _wrap_pad(panorama: np.ndarray) -> np.ndarray:
    # One extra column (the first, repeated) so bilinear lookup across the 360° seam is exact.
    return np.concatenate([panorama, panorama[:, :1]], axis=1)


def remap_wrapped(padded: np.ndarray, map_x: np.ndarray, map_y: np.ndarray, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """Bilinear lookup in a panorama padded by :func:`_wrap_pad` (columns already wrapped)."""
    return cv2.remap(padded, map_x, map_y, interpolation, borderMode=cv2.BORDER_REPLICATE)


def check_supersample(supersample: int) -> int:
    """``supersample`` as an int in [1, :data:`MAX_SUPERSAMPLE`], else a :class:`ParameterError`."""
    if isinstance(supersample, bool) or not float(supersample).is_integer() or not 1 <= supersample <= MAX_SUPERSAMPLE:
        raise ParameterError("supersample", f"supersample must be a whole number in 1..{MAX_SUPERSAMPLE}, "
                                            f"got {supersample!r}")
    return int(supersample)


def supersampled(camera: Camera, supersample: int) -> Camera:
    """The camera ``supersample`` times as large in each direction, with the same field of view.

    Its focal length is ``supersample`` times as long, so the block of N×N of its pixels under one
    pixel of ``camera`` looks at that pixel's square: sub-pixel centres at offsets (k − (N−1)/2)/N,
    k = 0…N−1, of a view pixel, symmetric about the pixel's centre.
    """
    n = check_supersample(supersample)
    return camera if n == 1 else Camera(camera.width * n, camera.height * n, camera.hfov_deg)


def _shrink(view: np.ndarray, camera: Camera) -> np.ndarray:
    # INTER_AREA by a whole factor is the plain N×N block mean (rounded for uint8).
    if view.shape[:2] == (camera.height, camera.width):
        return view
    return cv2.resize(view, (camera.width, camera.height), interpolation=cv2.INTER_AREA)


def cut_view(panorama: np.ndarray, camera: Camera, heading_deg: float, pitch_deg: float = 0.0,
             supersample: int = 1) -> np.ndarray:
    """Cut one pinhole view at a heading out of an equirectangular panorama.

    ``supersample`` 1 looks each pixel up bilinearly; N > 1 cuts the view at N× its size
    (:func:`supersampled`) and shrinks it with ``cv2.INTER_AREA`` (each pixel the mean of N×N samples).
    """
    h, w = panorama.shape[:2]
    check_remap_size(w, h, "a panorama", pad=1)  # the seam column of _wrap_pad
    big = supersampled(camera, supersample)
    check_remap_size(big.width, big.height, "a (supersampled) view")
    map_x, map_y = equirect_maps(big, w, h, heading_deg, pitch_deg)
    return _shrink(remap_wrapped(_wrap_pad(panorama), map_x, map_y), camera)


class PanoramaCutter:
    """Cut many views from one panorama, with the remap table computed once per camera.

    A change of heading only shifts panorama columns (the azimuth of every ray
    moves by the heading, its elevation stays), so the table for heading 0 serves
    every heading at a given pitch. ``supersample`` as :func:`cut_view` (the table
    is the supersampled camera's).
    """

    def __init__(self, panorama: np.ndarray, camera: Camera, pitch_deg: float = 0.0, supersample: int = 1):
        self.panorama = panorama
        self.camera = camera
        self.pitch_deg = float(pitch_deg)
        self.supersample = check_supersample(supersample)
        self._h, self._w = panorama.shape[:2]
        check_remap_size(self._w, self._h, "a panorama", pad=1)  # the seam column of _wrap_pad
        big = supersampled(camera, self.supersample)
        check_remap_size(big.width, big.height, "a (supersampled) view")
        self._padded = _wrap_pad(panorama)
        self._base_x, self._map_y = equirect_maps(big, self._w, self._h, 0.0, pitch_deg)
        self._base_x = self._base_x.astype(np.float64)

    def view(self, heading_deg: float) -> np.ndarray:
        """The pinhole view at ``heading_deg``."""
        shift = heading_deg * self._w / 360.0
        map_x = np.mod(self._base_x - shift, self._w).astype(np.float32)
        return _shrink(remap_wrapped(self._padded, map_x, self._map_y), self.camera)

    def views(self, headings_deg) -> np.ndarray:
        """Views at many headings, shape (n, height, width[, 3])."""
        return np.stack([self.view(h) for h in headings_deg])
