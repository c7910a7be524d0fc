"""The paint of a box room's faces: walls, floor, ceiling and poles (the photo room and the sports hall).

Each function paints one tile of the room's texture atlas in place from a seeded generator; the
order in which :class:`famcli.worlds.photo_room.PhotoRoom` calls them fixes the random stream, so a
seed gives the same room.
"""

from __future__ import annotations

import os

import cv2
import numpy as np

__all__ = ["paint_wall", "paint_floor", "paint_ceiling", "paint_pole", "skimage_texture", "ORANGE"]

#: The hall's poles.
ORANGE = np.array([255, 110, 10], dtype=np.float32)


def _skimage_data_dir() -> str:
    import skimage.data

    return os.path.dirname(skimage.data.__file__)


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cell_px: float) -> np.ndarray:
    # Value noise: a coarse random grid, bicubically enlarged; zero mean, s.d. about 1.
    gh, gw = max(2, int(np.ceil(h / cell_px)) + 2), max(2, int(np.ceil(w / cell_px)) + 2)
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    big = cv2.resize(coarse, (int(gw * cell_px), int(gh * cell_px)), interpolation=cv2.INTER_CUBIC)
    return big[:h, :w]


def skimage_texture(name: str, h: int, w: int) -> np.ndarray:
    """scikit-image's sample image ``name`` in grey, tiled to (h, w) float32; zeros if this scikit-image lacks it."""
    path = os.path.join(_skimage_data_dir(), f"{name}.png")
    from PIL import Image

    try:
        with Image.open(path) as im:
            tex = np.asarray(im.convert("L"))
    except OSError:  # texture absent from this scikit-image: plain floor
        return np.zeros((h, w), np.float32)
    reps = (int(np.ceil(h / tex.shape[0])), int(np.ceil(w / tex.shape[1])))
    return np.tile(tex, reps)[:h, :w].astype(np.float32)


def paint_wall(tile: np.ndarray, height_m: float, ppm: float, hall: bool, rng: np.random.Generator) -> None:
    """A wall tile: light grey plaster with a skirting board; in the hall, blue padding below 2 m and windows high up."""
    h, w = tile.shape[:2]
    base = 150.0 if not hall else 185.0
    g = base + 3.0 * _smooth_noise(rng, h, w, 0.6 * ppm) + 1.5 * rng.standard_normal((h, w)).astype(np.float32)
    rgb = np.repeat(g[..., None], 3, axis=2)
    z = height_m - (np.arange(h) + 0.5) / ppm  # height of each row, metres
    if hall:
        tint = np.array([0.95, 0.98, 1.03], np.float32)
        rgb *= tint
        pad = z < 2.0  # blue safety padding on the lower walls, in 1 m panels with dark seams
        cols_m = (np.arange(w) + 0.5) / ppm
        seam = np.abs(cols_m - np.round(cols_m)) < 1.0 / ppm
        panel = np.where(seam[:, None], 0.6, 1.0) * np.array([40, 70, 140], np.float32)
        rgb[pad] = panel[None] * (1.0 + 0.02 * (g[pad] - base))[..., None]
        band = (z > 6.0) & (z < 7.0)  # a row of windows high up
        win = ((cols_m % 4.0) > 0.4)[None, :] & band[:, None]
        rgb[win] = np.array([215, 228, 240], np.float32)
    else:
        rgb[z < 0.10] = 95.0  # skirting board
    tile[:] = np.clip(rgb, 0, 255).astype(np.uint8)


def paint_floor(floor: np.ndarray, room_box_m, size_m, ppm: float, hall: bool, rng: np.random.Generator) -> None:
    """The floor tile: carpet tiles in the room; in the hall, wooden planks with court lines."""
    h, w = floor.shape[:2]
    xs = (np.arange(w) + 0.5) / ppm + room_box_m[0]
    ys = room_box_m[3] - (np.arange(h) + 0.5) / ppm
    if hall:
        plank = (np.floor((ys + 30) / 0.12)).astype(int)  # planks 12 cm wide along x
        shade = rng.uniform(-12, 12, plank.max() + 1)[plank]
        wood = np.array([196, 150, 96], np.float32)[None, None] + shade[:, None, None]
        grain = 4.0 * _smooth_noise(rng, h, w, 0.3 * ppm)[..., None]
        rgb = np.broadcast_to(wood, (h, w, 3)) + grain
        L, W = size_m[:2]
        lw = 0.06
        court = np.zeros((h, w), bool)
        ax, ay = np.abs(xs)[None, :], np.abs(ys)[:, None]
        cx, cy = L / 2 - 1.5, W / 2 - 1.5  # court boundary 1.5 m in from the walls
        court |= (np.abs(ax - cx) < lw) & (ay <= cy)
        court |= (np.abs(ay - cy) < lw) & (ax <= cx)
        court |= (np.abs(ys)[:, None] < lw) & (ax <= cx)  # the centre line, y = 0
        court |= np.abs(np.hypot(xs[None, :], ys[:, None]) - 3.0) < lw  # centre circle
        rgb = np.where(court[..., None], np.array([240, 240, 235], np.float32), rgb)
    else:
        tile_m = 0.5  # carpet tiles with a real texture (scikit-image's gravel) at low contrast
        ix = np.floor((xs - room_box_m[0]) / tile_m).astype(int)
        iy = np.floor((room_box_m[3] - ys) / tile_m).astype(int)
        shades = rng.uniform(-8, 8, (iy.max() + 1, ix.max() + 1))
        base = 105.0 + shades[iy[:, None], ix[None, :]]
        grav = skimage_texture("gravel", h, w)
        g = base + 0.12 * (grav - grav.mean())
        rgb = np.stack([g * 0.95, g * 0.92, g * 0.88], axis=-1)
    floor[:] = np.clip(rgb, 0, 255).astype(np.uint8)


def paint_ceiling(ceil: np.ndarray, ppm: float, hall: bool, rng: np.random.Generator) -> None:
    """The ceiling tile: panels and lights in the room; in the hall, beams and strip lights."""
    h, w = ceil.shape[:2]
    xs = (np.arange(w) + 0.5) / ppm
    ys = (np.arange(h) + 0.5) / ppm
    g = np.full((h, w), 215.0 if not hall else 170.0, np.float32) + 2.0 * _smooth_noise(rng, h, w, 0.5 * ppm)
    if hall:
        lights = ((xs % 5.0) < 0.3)[None, :] & ((ys % 10.0) > 1.0)[:, None]  # strip lights along y
        beams = ((ys % 6.0) < 0.25)[:, None] & np.ones((1, w), bool)
        g = np.where(beams, 120.0, g)
        g = np.where(lights, 252.0, g)
    else:
        grid = ((xs % 0.6) < 1.5 / ppm)[None, :] | ((ys % 0.6) < 1.5 / ppm)[:, None]  # panel grid
        g = np.where(grid, 175.0, g)
        lx = ((xs + 0.3) % 2.4) < 0.6
        ly = ((ys + 0.3) % 2.4) < 1.2
        g = np.where(lx[None, :] & ly[:, None], 250.0, g)
    ceil[:] = np.clip(np.repeat(g[..., None], 3, axis=2), 0, 255).astype(np.uint8)


def paint_pole(tile: np.ndarray, height_m: float, ppm: float) -> None:
    """A pole's tile (its surface unrolled): orange, with baked light from +x+y and a dark band every metre."""
    h, w = tile.shape[:2]
    az = (np.arange(w) + 0.5) / w * 2 * np.pi - np.pi
    # Light from the +x+y+z side (baked Lambert shading), plus a dark band every metre.
    light = 0.7 + 0.3 * np.clip(np.cos(az - np.pi / 4), 0, 1)
    rgb = ORANGE[None, None, :] * light[None, :, None] * np.ones((h, 1, 1), np.float32)
    z = height_m - (np.arange(h) + 0.5) / ppm
    rgb[np.abs((z % 1.0) - 0.5) < 0.04] *= 0.25  # mid-metre bands; both ends stay orange
    tile[:] = np.clip(rgb, 0, 255).astype(np.uint8)
