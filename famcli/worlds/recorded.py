"""Homing along recorded sequences: the view is the recorded frame at the nearest place and heading.

A recorded world is a dataset of rotation sequences at places (docs/architecture.md §6), e.g.
the thesis's Cyberzoo grid of 25 rotation videos, extracted with ``famcli extract
video --rotation --placements``. A place's position is the mean x, y of its
frames. ``view(x, y, z, heading)`` picks the place nearest to (x, y) in the
plane, then the frame there whose heading is nearest (wrapped) to the requested
one. z and pitch are ignored: the recording has one height.

Every lookup is recorded: :attr:`RecordedWorld.max_lookup_distance_m` and
:attr:`RecordedWorld.max_heading_error_deg` say how far the world had to reach,
so a homing run can report leaving the recorded area.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import cv2
import numpy as np

from famcli.angles import angle_diff_deg
from famcli.camera import Camera, warn_aspect_change
from famcli.dataset import Dataset
from famcli.infra.errors import DatasetError, InputError
from famcli.worlds.base import World

__all__ = ["RecordedWorld"]


class RecordedWorld(World):
    """Nearest recorded view in a dataset of rotation sequences at places.

    Parameters
    ----------
    dataset : Dataset
        Frames with ``place`` names, finite ``x``, ``y`` and ``heading_deg``
        (frames without a place or a heading are ignored).
    cache_size : int
        Decoded frames kept (least recently used dropped); frames are read lazily.

    Notes
    -----
    A frame whose size differs from the requested camera's is resized to it
    (``INTER_AREA`` when shrinking, ``INTER_LINEAR`` when enlarging); the field of
    view is not changed (the recording's camera is what it is). Greyscale frames
    are returned as RGB with three equal channels.
    """

    is_recorded = True

    name = "recorded"

    def __init__(self, dataset: Dataset, cache_size: int = 256):
        self.dataset = dataset
        f = dataset.frames
        usable = (f["place"] != "") & f["x"].notna() & f["y"].notna() & f["heading_deg"].notna()
        if not usable.any():
            raise DatasetError(
                f"{dataset.root}: no frames with a place, x, y and heading_deg: a recorded world needs "
                "rotation sequences at places (turns extracted with 'famcli extract video' as rotations, "
                "with a placements file)"
            )
        self.place_names: list[str] = []
        centres, self._positions, self._headings = [], [], []
        sel = f[usable]
        for name, group in sel.groupby("place", sort=False):
            self.place_names.append(str(name))
            centres.append((group["x"].mean(), group["y"].mean()))
            order = np.argsort(group["heading_deg"].to_numpy(), kind="stable")
            self._positions.append(group.index.to_numpy()[order])
            self._headings.append(group["heading_deg"].to_numpy(dtype=float)[order])
        #: (n_places, 2) mean x, y of each place's frames, metres.
        self.place_xy_m = np.asarray(centres, dtype=np.float64)
        z = sel["z"].dropna()
        #: The recording's mean height (metres; 0 when it has none); views ignore z.
        self.default_z_m = float(z.mean()) if len(z) else 0.0
        self.cache_size = int(cache_size)
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self.reset_stats()

    def reset_stats(self) -> None:
        """Forget the largest lookup distance and heading error seen so far."""
        self.max_lookup_distance_m = 0.0
        self.max_heading_error_deg = 0.0
        self.lookups = 0

    # -- lookup -------------------------------------------------------------------------
    def nearest_place(self, x: float, y: float) -> tuple[int, float]:
        """Index of the place nearest to (x, y) and its distance in metres."""
        d = np.hypot(self.place_xy_m[:, 0] - x, self.place_xy_m[:, 1] - y)
        k = int(np.argmin(d))
        return k, float(d[k])

    def lookup(self, x: float, y: float, heading_deg: float) -> tuple[int, float, float]:
        """The frame a pose sees.

        Returns
        -------
        frame_position : int
            Row (positional) in ``dataset.frames``.
        distance_m : float
            Distance in the plane from (x, y) to the place's centre.
        heading_error_deg : float
            Recorded heading minus requested heading, wrapped to [-180, 180).
        """
        k, dist = self.nearest_place(x, y)
        err = angle_diff_deg(self._headings[k], float(heading_deg))
        j = int(np.argmin(np.abs(err)))
        err_j = float(err[j])
        self.lookups += 1
        self.max_lookup_distance_m = max(self.max_lookup_distance_m, dist)
        self.max_heading_error_deg = max(self.max_heading_error_deg, abs(err_j))
        return int(self._positions[k][j]), dist, err_j

    def check_inside(self, x_m: np.ndarray, y_m: np.ndarray, limit_m: float, what: str = "the route") -> None:
        """Refuse points farther than ``limit_m`` from every recorded place (a view there would be a guess).

        Raises :class:`InputError` naming the first such point, its distance,
        the place nearest to it and the limit, all in metres.
        """
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        d = np.hypot(x[:, None] - self.place_xy_m[None, :, 0], y[:, None] - self.place_xy_m[None, :, 1])
        nearest = d.argmin(axis=1)
        dist = d[np.arange(len(x)), nearest]
        outside = np.flatnonzero(dist > limit_m)
        if len(outside):
            i = int(outside[0])
            k = int(nearest[i])
            px, py = self.place_xy_m[k]
            raise InputError(
                f"{what} leaves the recorded area: its point {i} at ({x[i]:.2f}, {y[i]:.2f}) m is {dist[i]:.2f} m "
                f"from the nearest recorded place ({self.place_names[k]} at ({px:.2f}, {py:.2f}) m), farther than "
                f"the {limit_m:.2f} m a view may be looked up from ({len(outside)} of its {len(x)} points are); "
                f"the recorded places span x [{self.place_xy_m[:, 0].min():.2f}, {self.place_xy_m[:, 0].max():.2f}], "
                f"y [{self.place_xy_m[:, 1].min():.2f}, {self.place_xy_m[:, 1].max():.2f}] m")

    def frame(self, position: int) -> np.ndarray:
        """Frame ``position`` as RGB uint8, through the LRU cache."""
        img = self._cache.get(position)
        if img is not None:
            self._cache.move_to_end(position)
            return img
        img = self.dataset.read_image(position)
        if self.cache_size > 0:
            self._cache[position] = img
            while len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        return img

    # -- World API ----------------------------------------------------------------------
    def view(self, x: float, y: float, z: float, heading_deg: float, camera: Camera, pitch_deg: float = 0.0) -> np.ndarray:
        """The recorded frame nearest to the pose (z and pitch ignored), at the camera's size."""
        pos, _, _ = self.lookup(x, y, heading_deg)
        img = self.frame(pos)
        if img.ndim == 2:
            img = np.repeat(img[..., None], 3, axis=2)
        h, w = img.shape[:2]
        if (w, h) != (camera.width, camera.height):
            warn_aspect_change((w, h), (camera.width, camera.height), f"recorded frames of {self.dataset.root}")
            shrink = camera.width < w or camera.height < h
            img = cv2.resize(img, (camera.width, camera.height), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
        return img

    def bounds(self) -> tuple[float, float, float, float]:
        xy = self.place_xy_m
        return float(xy[:, 0].min()), float(xy[:, 0].max()), float(xy[:, 1].min()), float(xy[:, 1].max())

    def describe(self) -> dict[str, Any]:
        from famcli.infra.provenance import sha256_tree

        return {
            "name": self.name,
            "dataset": str(self.dataset.root),
            "dataset_sha256": sha256_tree(self.dataset.root),
            "places": len(self.place_names),
            "frames": int(sum(len(p) for p in self._positions)),
            "camera": self.dataset.meta.get("camera"),
            "max_lookup_distance_m": self.max_lookup_distance_m,
            "max_heading_error_deg": self.max_heading_error_deg,
        }
