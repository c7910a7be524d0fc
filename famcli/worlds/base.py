"""The World protocol (docs/architecture.md §6): look into a world from any pose.

``view(x, y, z, heading_deg, camera, pitch_deg=0)`` returns an RGB uint8 image
(camera.height, camera.width, 3). Positions in metres (REP-103), headings in
degrees counter-clockwise from +x.
"""

from __future__ import annotations

import abc
from typing import Any, ClassVar

import numpy as np

from famcli.camera import Camera

__all__ = ["World", "camera_height_m"]


class World(abc.ABC):
    """A world that renders (or looks up) the view from a camera pose."""

    name: str = ""
    #: A recorded world answers with the nearest recorded view (it has ``lookup`` and ``place_xy_m``);
    #: the others render every pose.
    is_recorded: ClassVar[bool] = False
    #: (xmin, xmax, ymin, ymax, zmin, zmax) of the room box of worlds inside one, else None.
    room_box_m: Any = None
    #: Where a panorama world's panorama was taken (x, y, z), else None.
    capture_m: Any = None
    #: The camera height (world z, metres) to record or fly at when none is given.
    default_z_m: float = 1.0

    @abc.abstractmethod
    def view(self, x: float, y: float, z: float, heading_deg: float, camera: Camera, pitch_deg: float = 0.0) -> np.ndarray:
        """The RGB uint8 view (h, w, 3) from a pose."""

    def views(self, poses: np.ndarray, camera: Camera) -> np.ndarray:
        """Views for poses (n, 4) of x, y, z, heading_deg: (n, h, w, 3)."""
        poses = np.asarray(poses, dtype=float)
        return np.stack([self.view(*p[:4], camera=camera) for p in poses])

    def bounds(self) -> tuple[float, float, float, float] | None:
        """(xmin, xmax, ymin, ymax) of the free space, metres, if the world knows it.

        Worlds inside a room box (``room_box_m`` = xmin, xmax, ymin, ymax, zmin, zmax) report its floor plan.
        """
        box = self.room_box_m
        if box is None:
            return None
        return float(box[0]), float(box[1]), float(box[2]), float(box[3])

    def describe(self) -> dict[str, Any]:
        """Parameters that identify this world (recorded in run.json)."""
        return {"name": self.name}


def camera_height_m(world: World) -> float:
    """The camera height (world z, metres) to record or fly at when none is given.

    A panorama room's capture height (where its view is exact), else the world's
    own ``default_z_m`` (the photo room's 1.5 m, a recorded dataset's mean z), else 1 m.
    """
    if world.capture_m is not None:
        return float(np.asarray(world.capture_m, dtype=float).reshape(3)[2])
    return float(world.default_z_m)
