"""Angle helpers. Degrees cross files and the CLI; radians carry ``_rad``."""

from __future__ import annotations

import numpy as np

__all__ = ["wrap_deg", "angle_diff_deg"]


def wrap_deg(angle_deg):
    """Wrap angles to [0, 360) degrees."""
    wrapped = np.mod(angle_deg, 360.0)
    # np.mod(-1e-17, 360) rounds to 360.0; fold it back to 0.
    wrapped = np.where(wrapped >= 360.0, 0.0, wrapped)
    return float(wrapped) if np.ndim(angle_deg) == 0 else wrapped


def angle_diff_deg(a_deg, b_deg):
    """Signed difference ``a - b`` wrapped to [-180, 180) degrees (350° apart is -10°)."""
    return np.mod(np.asarray(a_deg) - np.asarray(b_deg) + 180.0, 360.0) - 180.0
