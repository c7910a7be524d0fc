"""Small rotation and translation datasets cut from the real Poly Haven panoramas (made in tmp folders).

Rotation: one place per panorama, views every ``step`` degrees (PanoramaCutter).
Translation: a grid of places at one heading in famcli's panorama-room world (one
panorama projected on an assumed box room around its capture point).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from famcli.camera import Camera, PanoramaCutter
from famcli.dataset import DatasetWriter
from famcli.sources.panorama import read_panorama
from famcli.worlds.panorama_room import PanoramaRoom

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


def write_translation_dataset(target: Path, panorama: Path, n: int = 7, spacing_m: float = 0.5,
                              heading_deg: float = 90.0, camera: Camera = CAMERA) -> Path:
    """An n×n grid of places g{row}{col} centred on the origin, all views at ``heading_deg``."""
    # a 8×8×3 m box room around the capture point at (0, 0, 1): real texture, approximate parallax
    room = PanoramaRoom(read_panorama(panorama), room_box_m=(-4.0, 4.0, -4.0, 4.0, 0.0, 3.0), capture_m=(0.0, 0.0, 1.0))
    coords = (np.arange(n) - (n - 1) / 2) * spacing_m
    with DatasetWriter(target, name=target.name, source=str(panorama), camera=camera) as w:
        for r, y in enumerate(coords):
            for c, x in enumerate(coords):
                place = f"g{r}{c}"
                w.add(room.view(x, y, 1.0, heading_deg, camera), sequence="grid", x=float(x), y=float(y),
                      z=1.0, heading_deg=heading_deg, place=place)
    return target
