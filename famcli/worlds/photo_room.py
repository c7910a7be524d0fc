"""The embedded default world: a grey box room with framed real photographs on its walls.

Like the thesis's SmartUAV photo room (van Dalen 2016, §V: "an artificial gray
room, containing randomly placed frames with photographs", about 10 x 10 m),
and optionally its sports hall (30 x 60 m, "two orange poles on the center line
of the hall"). Everything is made offline: the photographs are the real ones
shipped inside scikit-image's wheel (``skimage/data/``), read from the installed
package's folder (nothing is ever downloaded).

Geometry: the origin is the centre of the floor; x in [-L/2, L/2], y in
[-W/2, W/2], z in [0, H] with ``size_m = (L, W, H)`` (REP-103, z up). The six
faces are painted once into one texture atlas at ``px_per_m`` pixels per metre;
a view is one ``cv2.remap`` of that atlas from the points where the camera's
rays leave the box (:func:`famcli.worlds.box.ray_box_exit_planar`), or hit a
pole first (:func:`famcli.worlds.box.ray_vertical_cylinder`).

Wall texture coordinates (u to the right and v downwards, as seen from inside the
room facing the wall, so photographs are not mirrored), with v = H - z on every wall:

    x- wall: u = y - ymin     x+ wall: u = ymax - y
    y- wall: u = xmax - x     y+ wall: u = x - xmin
    floor:   u = x - xmin, v = ymax - y      ceiling: u = x - xmin, v = y - ymin
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

import cv2
import numpy as np

from famcli.camera import Camera
from famcli.infra.errors import InputError
from famcli.worlds.base import World
from famcli.worlds.room_paint import paint_ceiling, paint_floor, paint_pole, paint_wall
from famcli.worlds.box import (
    BoxRoomWorld,
    FACE_NAMES,
    RemapCache,
    as_box,
    pose_rays,
    ray_box_exit_planar,
    ray_vertical_cylinder_planar,
)

__all__ = ["PhotoRoom", "PHOTO_NAMES", "PHOTO_LICENCES", "bundled_photo", "available_photos"]

#: Photographs from scikit-image's wheel, in the order rooms use them (colour ones first). Only
#: those whose docstrings in ``skimage.data`` declare them public domain or CC0, so rendered
#: views can be shared freely.
PHOTO_NAMES: tuple[str, ...] = (
    "astronaut", "coffee", "chelsea", "rocket", "hubble_deep_field", "ihc", "retina", "camera", "coins",
)
_PHOTO_FILES = {
    "astronaut": "astronaut.png", "coffee": "coffee.png", "chelsea": "chelsea.png", "rocket": "rocket.jpg",
    "hubble_deep_field": "hubble_deep_field.jpg", "ihc": "ihc.png", "retina": "retina.jpg",
    "camera": "camera.png", "coins": "coins.png",
}
#: Licence of each photograph as scikit-image states it.
PHOTO_LICENCES = {
    "astronaut": "public domain (NASA)", "coffee": "CC0 (Rachel Michetti)", "chelsea": "CC0 (Stefan van der Walt)",
    "rocket": "public domain (SpaceX)", "hubble_deep_field": "public domain (NASA)",
    "ihc": "no known copyright restrictions", "retina": "CC0 (Mikael Häggström)", "camera": "CC0 (Lav Varshney)",
    "coins": "no known copyright restrictions",
}
_WALLS = (0, 1, 2, 3)


def _skimage_data_dir() -> str:
    import skimage.data

    return os.path.dirname(skimage.data.__file__)


def available_photos() -> list[str]:
    """Names in :data:`PHOTO_NAMES` whose files are in the installed scikit-image wheel."""
    root = _skimage_data_dir()
    return [n for n in PHOTO_NAMES if os.path.isfile(os.path.join(root, _PHOTO_FILES[n]))]


def bundled_photo(name: str) -> np.ndarray:
    """One of scikit-image's bundled photographs as RGB uint8, read from the installed package."""
    if name not in _PHOTO_FILES:
        raise InputError(f"unknown photograph {name!r} (known: {', '.join(PHOTO_NAMES)})")
    path = os.path.join(_skimage_data_dir(), _PHOTO_FILES[name])
    # Read the file itself, never skimage.data.<name>() (that may download); Pillow, because
    # libpng under OpenCV prints warnings about some of these files' colour profiles.
    from PIL import Image

    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"), dtype=np.uint8)
    except OSError:
        raise InputError(f"photograph {name!r} is not in the installed scikit-image ({path})") from None


class PhotoRoom(BoxRoomWorld, World):
    """A textured box room (or the sports hall) with framed photographs, rendered by one remap per view.

    Parameters
    ----------
    size_m : (L, W, H)
        Room length along x, width along y and height, metres. Default 10 x 10 x 3
        (the thesis's photo room), or 30 x 60 x 9 with ``hall=True``.
    seed : int
        Seeds the wall texture, the choice and placement of photographs, floor and
        ceiling patterns: the same seed gives the same room.
    n_photos : int or None
        Number of framed photographs (default 12 in the room, 10 in the hall);
        fewer are placed if the walls are full.
    hall : bool
        The sports hall: wooden floor with court lines, padded lower walls, strip
        lights, and two orange poles on the centre line (y = 0) at x = ±L/4.
    px_per_m : float or None
        Wall texture resolution (default 100 px/m in the room, 25 px/m in the hall).
    floor_px_per_m : float or None
        Floor and ceiling resolution (default 50 px/m in the room, 20 px/m in the
        hall): they are seen at grazing angles, and a smaller atlas renders faster.
    placements : list of dict, optional
        Photographs at given places instead of seeded ones: each
        ``{"name", "wall" ("x-", "x+", "y-", "y+"), "centre_m" (x, y, z) or "u_m"
        and "z_m", "size_m" (w, h)}``; ``name`` is a bundled photo or a key of ``images``.
    images : mapping of str to (h, w, 3) uint8, optional
        Extra pictures to hang (for tests and custom rooms).
    photo_size_m : (min, max)
        Range of a photograph's longer side (default 0.8-1.6 m, hall 2-4 m).
    frame_m : float
        Width of the dark frame around each photograph.
    poles : bool or None
        Draw the hall's poles (default: with ``hall``). ``pole_radius_m``,
        ``pole_height_m`` set their size.
    outside : {"error", "clamp"}
        A pose outside the room raises InputError, or is clamped inside.
    cache_size : int
        Remap tables kept per (camera, pose).

    Attributes
    ----------
    photos : list of dict
        Each hung photograph: name, wall, centre_m (x, y, z), size_m (w, h), frame_m.
    poles_m : list of dict
        Each pole: centre_m (x, y), radius_m, height_m.
    atlas : (h, w, 3) uint8
        The painted faces (one tile per face, see :attr:`tiles`).
    """

    name = "photo-room"

    def __init__(
        self,
        size_m: Sequence[float] | None = None,
        seed: int = 0,
        n_photos: int | None = None,
        hall: bool = False,
        px_per_m: float | None = None,
        floor_px_per_m: float | None = None,
        placements: Sequence[Mapping[str, Any]] | None = None,
        images: Mapping[str, np.ndarray] | None = None,
        photo_size_m: Sequence[float] | None = None,
        frame_m: float = 0.05,
        poles: bool | None = None,
        pole_radius_m: float = 0.15,
        pole_height_m: float = 4.0,
        outside: str = "error",
        cache_size: int = 64,
    ):
        self.hall = bool(hall)
        if self.hall:
            self.name = "sports-hall"
        #: A sensible flying height (metres) for renders and homing: about the photographs' height.
        self.default_z_m = 1.5
        if size_m is None:
            size_m = (30.0, 60.0, 9.0) if hall else (10.0, 10.0, 3.0)
        size = np.asarray(size_m, dtype=np.float64).reshape(-1)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InputError(f"room size must be three positive numbers L, W, H in metres, got {list(size_m)!r}")
        if outside not in ("error", "clamp"):
            raise InputError(f"outside must be 'error' or 'clamp', got {outside!r}")
        self.size_m = size
        L, W, H = size
        self.room_box_m = as_box((-L / 2, L / 2, -W / 2, W / 2, 0.0, H))
        self.seed = int(seed)
        self.px_per_m = float(px_per_m if px_per_m is not None else (25.0 if hall else 100.0))
        self.floor_px_per_m = float(floor_px_per_m if floor_px_per_m is not None else (20.0 if hall else 50.0))
        if not (self.px_per_m > 0 and self.floor_px_per_m > 0):
            raise InputError(f"px_per_m and floor_px_per_m must be positive, got {px_per_m}, {floor_px_per_m}")
        self.n_photos = int(n_photos if n_photos is not None else (10 if hall else 12))
        self.photo_size_m = tuple(photo_size_m or ((2.0, 4.0) if hall else (0.8, 1.6)))
        self.frame_m = float(frame_m)
        self.outside = outside
        self._images = dict(images or {})
        self._maps = RemapCache(cache_size)
        # Separate streams, so the photographs' placement does not depend on the texture resolution.
        rng_textures, rng_photos = (np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(2))

        self.poles_m: list[dict[str, Any]] = []
        if poles if poles is not None else self.hall:
            for px in (-L / 4, L / 4):
                self.poles_m.append({"centre_m": (float(px), 0.0), "radius_m": float(pole_radius_m),
                                     "height_m": float(min(pole_height_m, H))})

        self._layout()
        self.atlas = np.zeros((self._atlas_h, self._atlas_w, 3), np.uint8)
        self._paint_faces(rng_textures)
        self.photos: list[dict[str, Any]] = []
        if placements is not None:
            for p in placements:
                self._hang(self._placement_from_dict(p))
        else:
            self._place_seeded(rng_photos)
        self._paint_poles()

    # -- atlas layout -------------------------------------------------------------------
    def _face_size_m(self, face: int) -> tuple[float, float]:
        L, W, H = self.size_m
        return ((W, H), (W, H), (L, H), (L, H), (L, W), (L, W))[face]

    def _face_ppm(self, face: int) -> float:
        return self.px_per_m if face < 4 else self.floor_px_per_m

    def _layout(self) -> None:
        ppm = self.px_per_m
        sizes = [(int(np.ceil(w * self._face_ppm(f))), int(np.ceil(h * self._face_ppm(f))))
                 for f, (w, h) in enumerate(self._face_size_m(f) for f in range(6))]
        for p in self.poles_m:
            sizes.append((int(np.ceil(2 * np.pi * p["radius_m"] * ppm)) + 1, int(np.ceil(p["height_m"] * ppm))))
        # Rows: floor | ceiling, y- | y+, x- | x+, poles. One pixel of replicated border
        # around every tile keeps bilinear lookups at a tile's edge inside that tile.
        rows = [[4, 5], [2, 3], [0, 1], list(range(6, len(sizes)))]
        self.tiles: list[tuple[int, int, int, int]] = [None] * len(sizes)  # (ox, oy, w, h) of the interior
        y = 0
        width = 0
        for row in rows:
            if not row:
                continue
            x = 0
            for t in row:
                w, h = sizes[t]
                self.tiles[t] = (x + 1, y + 1, w, h)
                x += w + 2
            width = max(width, x)
            y += max(sizes[t][1] for t in row) + 2
        self._atlas_w, self._atlas_h = width, y
        if max(width, y) >= 32767:
            raise InputError(
                f"texture atlas {width}x{y} px is too large for OpenCV's remap (< 32767): lower px_per_m "
                f"(now {self.px_per_m:g}) for a {self.size_m[0]:g}x{self.size_m[1]:g}x{self.size_m[2]:g} m room"
            )
        # Affine maps hit point -> atlas (col, row): col = A . (x, y, z, 1), row = B . (x, y, z, 1).
        xmin, xmax, ymin, ymax, zmin, zmax = self.room_box_m
        uv = {  # face: (u coefficients, v coefficients) over (x, y, z, 1), in metres
            0: ((0, 1, 0, -ymin), (0, 0, -1, zmax)),
            1: ((0, -1, 0, ymax), (0, 0, -1, zmax)),
            2: ((-1, 0, 0, xmax), (0, 0, -1, zmax)),
            3: ((1, 0, 0, -xmin), (0, 0, -1, zmax)),
            4: ((1, 0, 0, -xmin), (0, -1, 0, ymax)),
            5: ((1, 0, 0, -xmin), (0, 1, 0, -ymin)),
        }
        self._A = np.zeros((6, 4), np.float32)
        self._B = np.zeros((6, 4), np.float32)
        for f in range(6):
            ox, oy, _, _ = self.tiles[f]
            fppm = np.float32(self._face_ppm(f))
            self._A[f] = np.asarray(uv[f][0], np.float32) * fppm
            self._B[f] = np.asarray(uv[f][1], np.float32) * fppm
            self._A[f, 3] += ox - 0.5  # pixel i covers [i, i+1) / ppm metres; remap centres at integers
            self._B[f, 3] += oy - 0.5
        faces = np.arange(6)
        self._col_scale = np.where(faces < 2, self._A[:, 1], self._A[:, 0]).astype(np.float32)
        self._row_scale = np.where(faces >= 4, self._B[:, 1], self._B[:, 2]).astype(np.float32)
        self._col_offset = self._A[:, 3].copy()
        self._row_offset = self._B[:, 3].copy()

    def _tile(self, t: int) -> np.ndarray:
        ox, oy, w, h = self.tiles[t]
        return self.atlas[oy : oy + h, ox : ox + w]

    def _seal_borders(self) -> None:
        for ox, oy, w, h in self.tiles:
            tile = self.atlas[oy - 1 : oy + h + 1, ox - 1 : ox + w + 1]
            tile[0, 1:-1] = tile[1, 1:-1]
            tile[-1, 1:-1] = tile[-2, 1:-1]
            tile[:, 0] = tile[:, 1]
            tile[:, -1] = tile[:, -2]

    # -- painting (famcli/worlds/room_paint.py; this order fixes the random stream) --------------
    def _paint_faces(self, rng: np.random.Generator) -> None:
        for f in _WALLS:
            paint_wall(self._tile(f), self.size_m[2], self.px_per_m, self.hall, rng)
        paint_floor(self._tile(4), self.room_box_m, self.size_m, self.floor_px_per_m, self.hall, rng)
        paint_ceiling(self._tile(5), self.floor_px_per_m, self.hall, rng)
        self._seal_borders()

    def _paint_poles(self) -> None:
        for k, pole in enumerate(self.poles_m):
            paint_pole(self._tile(6 + k), pole["height_m"], self.px_per_m)
        self._seal_borders()

    def _photo_image(self, name: str) -> np.ndarray:
        if name in self._images:
            img = np.asarray(self._images[name])
            if img.ndim == 2:
                img = np.repeat(img[..., None], 3, axis=2)
            if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                raise InputError(f"image {name!r} must be RGB uint8 (h, w, 3), got {img.dtype} {img.shape}")
            return img
        return bundled_photo(name)

    def _place_seeded(self, rng: np.random.Generator) -> None:
        names = available_photos() + [n for n in self._images if n not in PHOTO_NAMES]
        if not names:
            return
        order = list(rng.permutation(len(names)))
        lengths = np.array([self._face_size_m(f)[0] for f in _WALLS])
        H = self.size_m[2]
        z_lo, z_hi = (0.9, H - 0.3) if not self.hall else (2.4, min(H - 0.5, 6.0))
        taken: dict[int, list[tuple[float, float, float, float]]] = {f: [] for f in _WALLS}
        for k in range(self.n_photos):
            name = names[order[k % len(order)]]
            img = self._photo_image(name)
            aspect = img.shape[1] / img.shape[0]
            for _attempt in range(100):
                side = rng.uniform(*self.photo_size_m)
                w, h = (side, side / aspect) if aspect >= 1 else (side * aspect, side)
                wall = int(rng.choice(_WALLS, p=lengths / lengths.sum()))
                span = lengths[wall] - 2 * (0.3 + self.frame_m) - w
                zspan = (z_hi - z_lo) - h - 2 * self.frame_m
                if span <= 0 or zspan <= 0:
                    continue
                u = 0.3 + self.frame_m + w / 2 + rng.uniform(0, span)
                zc = z_lo + self.frame_m + h / 2 + rng.uniform(0, zspan)
                gap = self.frame_m + 0.15
                box = (u - w / 2 - gap, u + w / 2 + gap, zc - h / 2 - gap, zc + h / 2 + gap)
                if any(box[0] < b[1] and b[0] < box[1] and box[2] < b[3] and b[2] < box[3] for b in taken[wall]):
                    continue
                taken[wall].append(box)
                self._hang({"name": name, "wall": FACE_NAMES[wall], "u_m": u, "z_m": zc, "size_m": (w, h)})
                break

    def _placement_from_dict(self, p: Mapping[str, Any]) -> dict[str, Any]:
        if p.get("wall") not in FACE_NAMES[:4]:
            raise InputError(f"a photo's wall must be one of x-, x+, y-, y+, got {p.get('wall')!r}")
        wall = FACE_NAMES.index(p["wall"])
        out = {"name": str(p["name"]), "wall": p["wall"], "size_m": tuple(float(v) for v in p["size_m"])}
        if "centre_m" in p:
            c = np.asarray(p["centre_m"], dtype=float)
            axis, bound = divmod(wall, 2)
            if abs(c[axis] - self.room_box_m[wall]) > 0.01:
                raise InputError(
                    f"photo {p['name']!r}: centre {c.tolist()} is not on the {p['wall']} wall "
                    f"({'xyz'[axis]} = {self.room_box_m[wall]:g} m)"
                )
            u = float(self._A[wall, :3] @ c + self._A[wall, 3] + 0.5 - self.tiles[wall][0]) / self.px_per_m
            out.update(u_m=u, z_m=float(c[2]))
        else:
            out.update(u_m=float(p["u_m"]), z_m=float(p["z_m"]))
        return out

    def _wall_point(self, wall: int, u: float, z: float) -> tuple[float, float, float]:
        xmin, xmax, ymin, ymax = self.room_box_m[:4]
        x, y = {0: (xmin, ymin + u), 1: (xmax, ymax - u), 2: (xmax - u, ymin), 3: (xmin + u, ymax)}[wall]
        return float(x), float(y), float(z)

    def _hang(self, p: dict[str, Any]) -> None:
        wall = FACE_NAMES.index(p["wall"])
        w, h = p["size_m"]
        u, zc = p["u_m"], p["z_m"]
        tile = self._tile(wall)
        ppm, H = self.px_per_m, self.size_m[2]

        def rect(margin: float) -> tuple[int, int, int, int]:
            c0 = int(round((u - w / 2 - margin) * ppm))
            c1 = int(round((u + w / 2 + margin) * ppm))
            r0 = int(round((H - zc - h / 2 - margin) * ppm))
            r1 = int(round((H - zc + h / 2 + margin) * ppm))
            return max(c0, 0), min(c1, tile.shape[1]), max(r0, 0), min(r1, tile.shape[0])

        c0, c1, r0, r1 = rect(self.frame_m)
        if c1 <= c0 or r1 <= r0:
            raise InputError(f"photo {p['name']!r} at u={u:g} m, z={zc:g} m is not on the {p['wall']} wall")
        tile[r0:r1, c0:c1] = (35, 30, 28)  # the frame
        c0, c1, r0, r1 = rect(0.0)
        img = self._photo_image(p["name"])
        if c1 > c0 and r1 > r0:
            interp = cv2.INTER_AREA if img.shape[1] > c1 - c0 else cv2.INTER_LINEAR
            tile[r0:r1, c0:c1] = cv2.resize(img, (c1 - c0, r1 - r0), interpolation=interp)
        self._seal_borders()
        self.photos.append({
            "name": p["name"], "wall": p["wall"], "centre_m": self._wall_point(wall, u, zc),
            "size_m": (float(w), float(h)), "frame_m": self.frame_m,
        })

    # -- rendering ----------------------------------------------------------------------
    def _compute_maps(self, p: np.ndarray, heading_deg: float, pitch_deg: float, camera: Camera):
        dx, dy, dz = pose_rays(camera, heading_deg, pitch_deg)
        t, face, hx, hy, hz = ray_box_exit_planar(p, dx, dy, dz, self.room_box_m, faces=True)
        # Each face's column follows one coordinate (y on the x walls, x elsewhere) and its row
        # another (z on the walls, y on floor and ceiling): pick them, then one scale + offset
        # per face (the A, B tables) instead of a full affine map per pixel.
        P = np.where(face < 2, hy, hx)
        Q = np.where(face >= 4, hy, hz)
        face = face.astype(np.intp)  # np.take converts int8 indices on every call otherwise
        col = np.take(self._col_scale, face)
        col *= P
        col += np.take(self._col_offset, face)
        row = np.take(self._row_scale, face)
        row *= Q
        row += np.take(self._row_offset, face)
        for k, pole in enumerate(self.poles_m):
            if pitch_deg == 0.0 and not self._pole_in_view(p, heading_deg, camera, pole):
                continue
            tp = ray_vertical_cylinder_planar(p, dx, dy, dz, pole["centre_m"], pole["radius_m"], (0.0, pole["height_m"]))
            near = np.flatnonzero(tp < t)  # the nearer surface wins
            if near.size:
                ox, oy, w, _ = self.tiles[6 + k]
                tn = tp[near]
                t[near] = tn
                cx, cy = pole["centre_m"]
                az = np.arctan2(p[1] - cy + tn * dy[near], p[0] - cx + tn * dx[near])
                col[near] = ox - 0.5 + (az + np.pi) / (2 * np.pi) * w
                row[near] = oy - 0.5 + (pole["height_m"] - (p[2] + tn * dz[near])) * self.px_per_m
        shape = (camera.height, camera.width)
        return col.reshape(shape).astype(np.float32, copy=False), row.reshape(shape).astype(np.float32, copy=False)

    @staticmethod
    def _pole_in_view(p: np.ndarray, heading_deg: float, camera: Camera, pole: Mapping[str, Any]) -> bool:
        # Level camera: every ray's azimuth is within hfov/2 of the heading, so a pole whose
        # bearing is further off than that plus its angular radius cannot be seen.
        cx, cy = pole["centre_m"]
        dist = float(np.hypot(cx - p[0], cy - p[1]))
        if dist <= pole["radius_m"]:
            return False
        bearing = np.degrees(np.arctan2(cy - p[1], cx - p[0]))
        off = abs((bearing - heading_deg + 180.0) % 360.0 - 180.0)
        return off <= camera.hfov_deg / 2 + np.degrees(np.arcsin(pole["radius_m"] / dist)) + 1.0

    def view(self, x: float, y: float, z: float, heading_deg: float, camera: Camera, pitch_deg: float = 0.0) -> np.ndarray:
        """The RGB uint8 view (camera.height, camera.width, 3) from a pose inside the room."""
        map_x, map_y = self.maps(x, y, z, heading_deg, camera, pitch_deg)
        return cv2.remap(self.atlas, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "size_m": [float(v) for v in self.size_m],
            "room_box_m": [float(v) for v in self.room_box_m],
            "origin": "centre of the floor; x, y in [-L/2, L/2] x [-W/2, W/2], z up from the floor",
            "seed": self.seed,
            "hall": self.hall,
            "px_per_m": self.px_per_m,
            "floor_px_per_m": self.floor_px_per_m,
            "n_photos": len(self.photos),
            "photos": [
                {"name": p["name"], "wall": p["wall"], "centre_m": [round(v, 4) for v in p["centre_m"]],
                 "size_m": [round(v, 4) for v in p["size_m"]], "licence": PHOTO_LICENCES.get(p["name"], "user image")}
                for p in self.photos
            ],
            "poles": [dict(p, centre_m=list(p["centre_m"])) for p in self.poles_m],
            "outside": self.outside,
        }
