"""Small rotation and translation datasets cut from the real Poly Haven panoramas (made in tmp folders).

Rotation: one place per panorama, views every ``step`` degrees (PanoramaCutter).
Translation: a grid of places at one heading; views of one panorama projected on an
assumed box room around its capture point (rays from the camera hit the box and
look the colour up in the panorama: real texture, approximate parallax).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from famcli.camera import Camera, PanoramaCutter, direction_to_equirect, world_rays
from famcli.dataset import DatasetWriter
from famcli.sources.panorama import read_panorama

ROTATION_PANORAMAS = ("lebombo_1k.hdr", "empty_warehouse_01_1k.hdr", "studio_small_03_1k.hdr")
CAMERA = Camera(128, 72, 90.0)


def write_rotation_dataset(target: Path, panoramas: list[Path], step_deg: float = 5.0,
                           drop: dict[str, tuple[float, float]] | None = None, camera: Camera = CAMERA) -> Path:
    """Places p00, p01, … (one per panorama) at x = 0, 1, …; ``drop[place] = (lo, hi)`` leaves those headings out."""
    drop = drop or {}
    with DatasetWriter(target, name=target.name, source=[str(p) for p in panoramas], camera=camera) as w:
        for k, pano_path in enumerate(panoramas):
            place = f"p{k:02d}"
            cutter = PanoramaCutter(read_panorama(pano_path), camera)
            for j, h in enumerate(np.arange(0.0, 360.0, step_deg)):
                lo, hi = drop.get(place, (1.0, 0.0))
                if lo <= h <= hi:
                    continue
                w.add(cutter.view(h), sequence=place, t=j * 0.1, x=float(k), y=0.0, z=1.0, heading_deg=h, place=place)
    return target


def box_room_view(pano: np.ndarray, camera: Camera, x_m: float, y_m: float, z_m: float, heading_deg: float,
                  half_size_m: float = 4.0, height_m: float = 3.0) -> np.ndarray:
    """The view from (x, y, z) inside a box room [−half, half]² × [0, height] lined with the panorama."""
    d = world_rays(camera, heading_deg)
    p = np.array([x_m, y_m, z_m])
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(d[..., 0] > 0, (half_size_m - x_m) / d[..., 0], (-half_size_m - x_m) / d[..., 0])
        ty = np.where(d[..., 1] > 0, (half_size_m - y_m) / d[..., 1], (-half_size_m - y_m) / d[..., 1])
        tz = np.where(d[..., 2] > 0, (height_m - z_m) / d[..., 2], (0.0 - z_m) / d[..., 2])
    t = np.nanmin(np.stack([np.where(v > 0, v, np.inf) for v in (tx, ty, tz)]), axis=0)
    hit = p + t[..., None] * d
    centre = np.array([0.0, 0.0, 1.0])  # the panorama's capture point
    col, row = direction_to_equirect(hit - centre, pano.shape[1], pano.shape[0])
    padded = np.concatenate([pano, pano[:, :1]], axis=1)
    return cv2.remap(padded, col.astype(np.float32), row.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)


def write_translation_dataset(target: Path, panorama: Path, n: int = 7, spacing_m: float = 0.5,
                              heading_deg: float = 90.0, camera: Camera = CAMERA) -> Path:
    """An n×n grid of places g{row}{col} centred on the origin, all views at ``heading_deg``."""
    pano = read_panorama(panorama)
    coords = (np.arange(n) - (n - 1) / 2) * spacing_m
    with DatasetWriter(target, name=target.name, source=str(panorama), camera=camera) as w:
        for r, y in enumerate(coords):
            for c, x in enumerate(coords):
                place = f"g{r}{c}"
                w.add(box_room_view(pano, camera, x, y, 1.0, heading_deg), sequence="grid", x=float(x), y=float(y),
                      z=1.0, heading_deg=heading_deg, place=place)
    return target
