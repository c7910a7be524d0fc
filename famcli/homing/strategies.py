"""Heading strategies: which way is most familiar? (thesis §VII; Baddeley et al. 2012 §III).

Both strategies compare *stored parts* of views with a route memory:

- ``window`` (thesis): one forward image; windows as wide as the stored part
  (the centre third of a 90° view: 30°) slide across it in steps of
  ``step_px`` columns, placed symmetrically about the stored part's own
  position so that "straight on" is one of them. The best-matching window's
  centre column c is converted to a yaw offset with the pinhole model,
  ``yaw(c) − yaw(c_stored)``, where ``yaw(c) = atan((c_x − c) / f)``
  (:meth:`famcli.camera.Camera.column_to_yaw_deg`).
- ``scan`` (Baddeley): views are rendered at a fan of headings
  ``ψ + k·step`` with ``|k·step| ≤ width/2``; the stored part of each is
  scored and the most familiar heading wins.

Ties go to the smallest turn. The stored part is the model's crop
(:class:`famcli.model.FamiliarityModel`, one rule: :mod:`famcli.features.crop`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from famcli.camera import Camera
from famcli.infra.errors import ParameterError
from famcli.model import FamiliarityModel

__all__ = ["Decision", "WindowStrategy", "ScanStrategy", "make_strategy", "STRATEGIES"]

STRATEGIES = ("window", "scan")


@dataclass
class Decision:
    """A strategy's answer: turn by ``yaw_deg`` (counter-clockwise positive)."""

    yaw_deg: float
    familiarity: float
    candidates_yaw_deg: np.ndarray = field(repr=False)
    candidates_familiarity: np.ndarray = field(repr=False)


def _best(yaw_deg: np.ndarray, familiarity: np.ndarray) -> int:
    # Highest familiarity; among equals the smallest turn (then the leftmost, for determinism).
    order = np.lexsort((yaw_deg, np.abs(yaw_deg), -familiarity))
    return int(order[0])


Look = Callable[[Sequence[float]], np.ndarray]  # heading offsets (deg) -> views (n, h, w, 3)


class WindowStrategy:
    """The thesis's strategy: the best-matching window of the forward image sets the heading.

    Windows have the width of the model's stored part (its crop).

    Parameters
    ----------
    step_px : int
        Columns between neighbouring windows (1 = every position, the finest
        steering resolution: about ``hfov / width`` degrees).
    """

    name = "window"

    def __init__(self, step_px: int = 1):
        if step_px < 1:
            raise ParameterError("step_px", f"window step_px must be at least 1 pixel, got {step_px}")
        self.step_px = int(step_px)

    def windows(self, camera: Camera, bounds: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """Left columns of the windows and their yaw offsets in degrees.

        ``bounds`` are the stored part's columns ``[x0, x1)`` (the model's
        :meth:`~famcli.model.FamiliarityModel.crop_bounds`). Windows sit at
        ``x0 + k·step_px`` for every integer k that keeps them inside the image.
        """
        x0, x1 = bounds
        ww = x1 - x0
        k_lo = -(x0 // self.step_px)
        k_hi = (camera.width - ww - x0) // self.step_px
        starts = x0 + self.step_px * np.arange(k_lo, k_hi + 1)
        centre_stored = x0 + (ww - 1) / 2.0
        yaw_deg = camera.column_to_yaw_deg(starts + (ww - 1) / 2.0) - camera.column_to_yaw_deg(centre_stored)
        return starts, np.asarray(yaw_deg, dtype=float)

    def decide_image(self, image: np.ndarray, camera: Camera, model: FamiliarityModel) -> Decision:
        """Decide from one forward image (h, w[, 3])."""
        x0, x1 = model.crop_bounds(camera.width)
        starts, yaw_deg = self.windows(camera, (x0, x1))
        f = model.score_windows(np.asarray(image), starts, x1 - x0)
        i = _best(yaw_deg, f)
        return Decision(float(yaw_deg[i]), float(f[i]), yaw_deg, f)

    def decide(self, look: Look, camera: Camera, model: FamiliarityModel) -> Decision:
        return self.decide_image(look(self.view_offsets_deg())[0], camera, model)

    def view_offsets_deg(self) -> np.ndarray:
        """Heading offsets of the views one decision looks at: the forward view only."""
        return np.array([0.0])

    def get_params(self) -> dict:
        return {"name": self.name, "step_px": self.step_px}


class ScanStrategy:
    """Baddeley's strategy: render a fan of headings, the most familiar one wins.

    Parameters
    ----------
    width_deg : float
        Total width of the fan (offsets within ±width/2).
    step_deg : float
        Spacing of the fan's headings.

    Each view is scored through the model, which keeps its stored part (crop).
    """

    name = "scan"

    def __init__(self, width_deg: float = 90.0, step_deg: float = 5.0):
        if not width_deg >= 0:
            raise ParameterError("width_deg", f"scan width_deg must be at least 0 degrees, got {width_deg}")
        if not step_deg > 0:
            raise ParameterError("step_deg", f"scan step_deg must be positive, got {step_deg}")
        self.width_deg = float(width_deg)
        self.step_deg = float(step_deg)

    def offsets_deg(self) -> np.ndarray:
        k = int(np.floor(self.width_deg / 2.0 / self.step_deg + 1e-9))
        return self.step_deg * np.arange(-k, k + 1, dtype=float)

    def decide(self, look: Look, camera: Camera, model: FamiliarityModel) -> Decision:
        offsets = self.offsets_deg()
        f = model.score(look(offsets))
        i = _best(offsets, f)
        return Decision(float(offsets[i]), float(f[i]), offsets, f)

    def get_params(self) -> dict:
        return {"name": self.name, "width_deg": self.width_deg, "step_deg": self.step_deg}

    def view_offsets_deg(self) -> np.ndarray:
        """Heading offsets of the views one decision looks at: the fan."""
        return self.offsets_deg()


def make_strategy(name: str, window_step_px: int = 1, scan_width_deg: float = 90.0, scan_step_deg: float = 5.0):
    """Build ``window`` or ``scan`` by name."""
    if name == "window":
        return WindowStrategy(step_px=window_step_px)
    if name == "scan":
        return ScanStrategy(width_deg=scan_width_deg, step_deg=scan_step_deg)
    raise ParameterError("strategy", f"unknown strategy {name!r} (known: {', '.join(STRATEGIES)})")
