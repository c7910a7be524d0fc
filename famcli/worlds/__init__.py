"""Worlds to look into from any pose (docs/architecture.md §6).

- :class:`PhotoRoom` (``photo-room``, ``sports-hall``): the embedded default, offline.
- :class:`PanoramaRoom` (``panorama-room:NAME_OR_PATH``): a real panorama on an assumed room box.
- :class:`RecordedWorld` (a dataset folder): the nearest recorded frame.

:func:`load_world` turns a spec string (as the CLI takes it) into one of them.
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path
from typing import Any

from famcli.infra.errors import InputError
from famcli.worlds.base import World
from famcli.worlds.panorama_room import PanoramaRoom
from famcli.worlds.photo_room import PhotoRoom
from famcli.worlds.recorded import RecordedWorld

__all__ = ["World", "PhotoRoom", "PanoramaRoom", "RecordedWorld", "load_world", "WORLD_FORMS"]

WORLD_FORMS = (
    "photo-room",
    "sports-hall",
    "panorama-room:NAME_OR_PATH (a catalog panorama or an equirectangular image file)",
    "a dataset folder of rotation sequences at places (a recorded world)",
)


def _construct(cls, spec: str, **options: Any):
    params = inspect.signature(cls.__init__).parameters
    unknown = [k for k in options if k not in params]
    if unknown:
        known = [p for p in params if p not in ("self", "panorama")]
        raise InputError(f"world {spec!r} has no option {unknown[0]!r} (options: {', '.join(known)})")
    return cls(**options)


def _panorama_room(target: str, spec: str, **options: Any) -> PanoramaRoom:
    from famcli.catalog import resolve_panorama
    from famcli.sources.panorama import read_panorama

    if not target:
        raise InputError("panorama-room needs a panorama: panorama-room:NAME (catalog) or panorama-room:FILE")
    path, entry = resolve_panorama(target)
    box_rel = options.pop("room_box_m", None)
    height = options.pop("capture_height_m", None)
    if box_rel is None and entry is not None:
        box_rel = entry.get("room_box_m")
    if height is None and entry is not None:
        height = entry.get("capture_height_m")
    if box_rel is None:
        raise InputError(
            f"panorama {str(path)!r} has no room box: it is not an indoor catalog panorama; give room_box_m="
            "[xmin, xmax, ymin, ymax, zmin, zmax] (metres around the capture point) and capture_height_m"
        )
    box_rel = [float(v) for v in box_rel]
    if len(box_rel) != 6:
        raise InputError(f"room_box_m needs six numbers xmin, xmax, ymin, ymax, zmin, zmax, got {box_rel!r}")
    height = float(-box_rel[4] if height is None else height)
    # World frame: the floor below the capture point is the origin, z up; the box is given around the camera.
    box = (box_rel[0], box_rel[1], box_rel[2], box_rel[3], box_rel[4] + height, box_rel[5] + height)
    pano = read_panorama(path)
    label = entry["name"] if entry is not None else Path(path).name
    return _construct(PanoramaRoom, spec, panorama=pano, room_box_m=box, capture_m=(0.0, 0.0, height),
                      name=label, source=str(path), **options)


def load_world(spec: str, **options: Any) -> World:
    """Make a world from a spec string.

    Parameters
    ----------
    spec : str
        ``photo-room``; ``sports-hall``; ``panorama-room:NAME_OR_PATH`` (a catalog
        panorama, looked up with :func:`famcli.catalog.resolve_panorama`, or an
        image file); or the path of a dataset folder (a :class:`RecordedWorld`).
    **options
        Passed to the world's constructor. For ``panorama-room``: ``room_box_m``
        (metres around the capture point, as in the catalog) and
        ``capture_height_m`` override the catalog entry's; the world's origin is
        the floor below the capture point, so the panorama sits at
        (0, 0, capture_height_m).

    Raises
    ------
    InputError
        An unknown spec (the message lists the forms), an unknown option, or a
        panorama without a room box.
    """
    text = str(spec).strip()
    low = text.lower()
    if low in ("photo-room", "photoroom", "photo_room"):
        return _construct(PhotoRoom, text, **options)
    if low in ("sports-hall", "sportshall", "sports_hall"):
        options.setdefault("hall", True)
        return _construct(PhotoRoom, text, **options)
    if low.startswith("panorama-room:") or low == "panorama-room":
        return _panorama_room(text.split(":", 1)[1].strip() if ":" in text else "", text, **options)
    if text and os.path.isdir(text):
        from famcli.dataset import Dataset

        return _construct(RecordedWorld, text, dataset=Dataset.read(text), **options)
    raise InputError(f"unknown world {text!r}; a world is one of: " + "; ".join(WORLD_FORMS))
