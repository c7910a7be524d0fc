"""A real equirectangular panorama projected onto an assumed room box: real textures, approximate parallax.

The panorama was taken at ``capture_m``. We assume every pixel of it shows a
point on the walls, floor or ceiling of an axis-aligned box ``room_box_m``
around that point. A camera at another pose sends each ray ``p + t d`` to the
box; it leaves the box at the hit point ``q`` (:func:`famcli.worlds.box.ray_box_exit`),
and its colour is the panorama's colour in the direction ``q - capture_m``
(bilinear; the panorama is extended cyclically by a few columns so lookups
across the 360° seam need no wrapping).

At the capture point ``q - capture_m`` is parallel to ``d``, so the view is exactly
the pinhole cut of the panorama (:func:`famcli.camera.cut_view`). Elsewhere the
parallax is right for things that really lie on the box faces and wrong for
furniture or anything in between (it is painted onto the wall behind it).
"""

from __future__ import annotations

from typing import Any, Sequence

import cv2
import numpy as np

from famcli.camera import Camera, check_remap_size
from famcli.infra.limits import check_memory
from famcli.infra.errors import InputError
from famcli.worlds.base import World
from famcli.worlds.box import BoxRoomWorld, RemapCache, as_box, check_inside, pose_rays, ray_box_exit_planar

__all__ = ["PanoramaRoom"]


class PanoramaRoom(BoxRoomWorld, World):
    """Look into a panorama from any pose inside its room box.

    Parameters
    ----------
    panorama : (H, W, 3) uint8 ndarray
        Equirectangular panorama, RGB (docs/architecture.md §3: heading 0 at the centre column,
        heading increasing towards smaller columns, top row straight up).
    room_box_m : (xmin, xmax, ymin, ymax, zmin, zmax)
        The assumed room, metres, in the world frame.
    capture_m : (x, y, z)
        Where the panorama was taken (must lie inside the box).
    capture_heading_deg : float
        World heading that the panorama's centre column looks along.
    outside : {"error", "clamp"}
        A pose outside the box raises :class:`~famcli.infra.errors.InputError` ("error",
        default) or is moved to the nearest point inside ("clamp").
    cache_size : int
        Remap tables kept per (camera, pose), least recently used dropped.
    name : str
        A label recorded by :meth:`describe` (e.g. the catalog name).
    """

    name = "panorama-room"

    def __init__(
        self,
        panorama: np.ndarray,
        room_box_m: Sequence[float],
        capture_m: Sequence[float] = (0.0, 0.0, 0.0),
        capture_heading_deg: float = 0.0,
        outside: str = "error",
        cache_size: int = 64,
        name: str = "",
        source: str = "",
    ):
        pano = np.asarray(panorama)
        if pano.ndim == 2:
            pano = np.repeat(pano[..., None], 3, axis=2)
        if pano.ndim != 3 or pano.shape[2] != 3 or pano.dtype != np.uint8:
            raise InputError(f"a panorama must be an RGB uint8 image (H, W, 3), got {pano.dtype} {pano.shape}")
        if pano.shape[1] < 2 * pano.shape[0] - 2 or pano.shape[1] > 2 * pano.shape[0] + 2:
            raise InputError(f"an equirectangular panorama is twice as wide as high, got {pano.shape[1]}x{pano.shape[0]}")
        if outside not in ("error", "clamp"):
            raise InputError(f"outside must be 'error' or 'clamp', got {outside!r}")
        self.panorama = pano
        self.room_box_m = as_box(room_box_m)
        self.capture_m = np.asarray(capture_m, dtype=np.float64).reshape(3)
        check_inside(self.capture_m, self.room_box_m, what="capture point")
        self.capture_heading_deg = float(capture_heading_deg)
        self.outside = outside
        self.label = name
        self.source = source
        self._h, self._w = pano.shape[:2]
        # The panorama's own heading is a column shift s; instead of wrapping every lookup
        # (np.mod per pixel) the panorama is extended cyclically once: one column before
        # column 0 and enough after the last that columns up to w + s + 1 exist.
        w = self._w
        self._shift_px = float(np.mod(self.capture_heading_deg * w / 360.0, w))
        cols = np.arange(-1, w + int(np.ceil(self._shift_px)) + 2) % w
        # Before the copy: remap reads no image beyond SHRT_MAX a side, and the copy can be up to twice the panorama.
        check_remap_size(w, self._h, "a panorama", pad=len(cols) - w)
        check_memory(float(self._h) * len(cols) * 3, f"the panorama room's padded copy of a {w}x{self._h} panorama",
                     param="panorama", advice="downscale the panorama")
        self._padded = np.ascontiguousarray(pano[:, cols])
        self._maps = RemapCache(cache_size)

    # -- geometry ---------------------------------------------------------------------
    def _compute_maps(self, p: np.ndarray, heading_deg: float, pitch_deg: float, camera: Camera):
        dx, dy, dz = pose_rays(camera, heading_deg, pitch_deg)
        _, _, hx, hy, hz = ray_box_exit_planar(p, dx, dy, dz, self.room_box_m, faces=False)
        c = self.capture_m.astype(np.float32)
        hx -= c[0]
        hy -= c[1]
        hz -= c[2]
        w, h = self._w, self._h
        az = np.arctan2(hy, hx)
        np.multiply(hx, hx, out=hx)
        hx += hy * hy
        el = np.arctan2(hz, np.sqrt(hx, out=hx))
        # direction_to_equirect with the panorama's heading added as a column shift; +1 for the
        # extra column in front (see __init__), so no wrap is needed.
        col = np.multiply(az, np.float32(-w / (2 * np.pi)), out=az)
        col += np.float32(w / 2.0 - 0.5 + self._shift_px + 1.0)
        row = np.multiply(el, np.float32(-h / np.pi), out=el)
        row += np.float32(0.5 * h - 0.5)
        shape = (camera.height, camera.width)
        return col.reshape(shape), row.reshape(shape)

    # -- World API ----------------------------------------------------------------------
    def view(self, x: float, y: float, z: float, heading_deg: float, camera: Camera, pitch_deg: float = 0.0) -> np.ndarray:
        """The RGB uint8 view (camera.height, camera.width, 3) from a pose (bilinear lookup)."""
        map_x, map_y = self.maps(x, y, z, heading_deg, camera, pitch_deg)
        return cv2.remap(self._padded, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "panorama": self.label or self.source,
            "source": self.source,
            "panorama_size": [int(self._w), int(self._h)],
            "room_box_m": [float(v) for v in self.room_box_m],
            "capture_m": [float(v) for v in self.capture_m],
            "capture_heading_deg": self.capture_heading_deg,
            "outside": self.outside,
        }
