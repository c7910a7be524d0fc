"""Open-loop route analysis: the heading a memory would steer to, frame by frame along a traversal.

Train on one recording of a route, walk a second recording of it (another
traversal, or the frames of the same one that were not stored), and at each
frame estimate the heading the memory would steer to::

    ψ_est = ψ_frame + yaw(best window)          (window strategy, thesis §VII)

against the route's true homing heading at the nearest route point, the
direction of the route polyline towards home there. The error
``wrap(ψ_est − ψ_true)`` against the distance along the route is the
heading-error-along-the-route analysis of navbench-style benchmarks.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np
import pandas as pd

from famcli.angles import angle_diff_deg, wrap_deg
from famcli.camera import Camera
from famcli.homing.strategies import WindowStrategy
from famcli.homing.trial import TrainingRoute
from famcli.model import FamiliarityModel

__all__ = [
    "route_homing_heading_deg", "nearest_route_point", "open_loop", "summarise_open_loop", "route_analysis",
    "OPEN_LOOP_COLUMNS",
]

OPEN_LOOP_COLUMNS = (
    "frame", "x", "y", "distance_m", "offset_m", "frame_heading_deg", "true_heading_deg", "estimated_heading_deg",
    "error_deg", "abs_error_deg", "familiarity",
)


def route_homing_heading_deg(route: TrainingRoute) -> np.ndarray:
    """Direction towards home along the route at each point (central differences), degrees."""
    dx, dy = np.gradient(route.x_m), np.gradient(route.y_m)
    return wrap_deg(np.degrees(np.arctan2(-dy, -dx)))


def nearest_route_point(route: TrainingRoute, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest route point to each (x, y) and the distance to it (brute force, vectorised)."""
    d2 = (np.asarray(x_m, float)[:, None] - route.x_m[None]) ** 2 + (np.asarray(y_m, float)[:, None] - route.y_m[None]) ** 2
    i = d2.argmin(axis=1)
    return i, np.sqrt(d2[np.arange(len(i)), i])


def open_loop(
    model: FamiliarityModel,
    route: TrainingRoute,
    chunks: Iterable[tuple[np.ndarray, np.ndarray]],
    frame_x_m: np.ndarray,
    frame_y_m: np.ndarray,
    frame_heading_deg: np.ndarray,
    camera: Camera,
    strategy: WindowStrategy | None = None,
) -> pd.DataFrame:
    """Heading errors along a traversal.

    Parameters
    ----------
    model : FamiliarityModel
        Trained on the route's stored views.
    route : TrainingRoute
        The trained route (home at index 0), giving the true heading.
    chunks : iterable of (positions, images)
        The test frames, streamed (e.g. :meth:`famcli.dataset.Dataset.iter_images`);
        ``positions`` index ``frame_x_m`` etc.
    frame_x_m, frame_y_m, frame_heading_deg : ndarray
        Poses of all test frames (indexed by ``positions``).
    camera : Camera
        The camera of the test frames.
    strategy : WindowStrategy
        Default: windows one third wide, 1 px apart.

    Returns
    -------
    pandas.DataFrame with :data:`OPEN_LOOP_COLUMNS`, one row per frame.
    """
    strategy = strategy or WindowStrategy()
    true_all = route_homing_heading_deg(route)
    cum = route.cumulative_m
    rows = []
    for positions, images in chunks:
        for p, img in zip(positions, images):
            d = strategy.decide_image(img, camera, model)
            rows.append((int(p), d.yaw_deg, d.familiarity))
    frame = np.array([r[0] for r in rows], dtype=int)
    yaw = np.array([r[1] for r in rows], dtype=float)
    fam = np.array([r[2] for r in rows], dtype=float)
    x, y, h = (np.asarray(a, float)[frame] for a in (frame_x_m, frame_y_m, frame_heading_deg))
    i, offset = nearest_route_point(route, x, y)
    est = wrap_deg(h + yaw)
    true = true_all[i]
    err = angle_diff_deg(est, true)
    return pd.DataFrame({
        "frame": frame, "x": x, "y": y, "distance_m": cum[i], "offset_m": offset, "frame_heading_deg": wrap_deg(h),
        "true_heading_deg": true, "estimated_heading_deg": est, "error_deg": err, "abs_error_deg": np.abs(err),
        "familiarity": fam,
    }, columns=list(OPEN_LOOP_COLUMNS))


def summarise_open_loop(errors: pd.DataFrame, keys=("representation", "memory")) -> pd.DataFrame:
    """Mean and median absolute heading error, and the fraction of frames within 10° / 30°."""
    keys = [k for k in keys if k in errors.columns]
    g = errors.groupby(keys, sort=False) if keys else errors.assign(_all="all").groupby("_all")
    out = g.agg(
        frames=("frame", "size"),
        mean_abs_error_deg=("abs_error_deg", "mean"),
        median_abs_error_deg=("abs_error_deg", "median"),
        within_10_deg=("abs_error_deg", lambda s: float((s <= 10).mean())),
        within_30_deg=("abs_error_deg", lambda s: float((s <= 30).mean())),
    ).reset_index()
    return out


def route_analysis(train_ds, test_ds=None, every: int = 2, specs=(), window_step_px: int = 1,
                   textons=None, seed: int = 0, progress=None):
    """Open-loop analysis of datasets: train on ``train_ds``, walk ``test_ds`` (or the unstored frames).

    Parameters
    ----------
    train_ds : famcli.dataset.Dataset
        A recorded traversal with poses (x, y, heading_deg).
    test_ds : Dataset, optional
        A second traversal; None walks the frames of ``train_ds`` not stored
        (every ``every``-th frame is stored, starting with the first).
    specs : sequence of famcli.model.ModelSpec
        The models (their crop is the stored part of each training frame).
    window_step_px : int
        The window step.
    textons : TextonDictionary, optional
        Else the fallback dictionary learned from the stored parts (seeded) when a spec needs it.
    progress : callable(iterable, desc, total) -> iterable, optional

    Returns
    -------
    errors : DataFrame (representation, memory + :data:`OPEN_LOOP_COLUMNS`)
    table : DataFrame (:func:`summarise_open_loop`)
    info : dict (frame counts, camera)

    Raises
    ------
    DatasetError
        A dataset without poses.
    InputError
        Fewer than two training frames or no test frame with a pose.
    """
    from famcli.infra.errors import DatasetError, InputError
    from famcli.homing.experiment import shared_textons
    from famcli.model import build_model

    same = test_ds is None
    test_ds = train_ds if same else test_ds
    for ds in (train_ds,) if same else (train_ds, test_ds):
        missing = [c for c in ("x", "y", "heading_deg") if ds.frames[c].isna().all()]
        if missing:
            raise DatasetError(f"{ds.root}: the route analysis needs poses, but {', '.join(missing)} are empty")
    n = len(train_ds)
    if same:
        train_idx = np.arange(0, n, every)
        test_idx = np.setdiff1d(np.arange(n), train_idx)
    else:
        train_idx, test_idx = np.arange(n), np.arange(len(test_ds))
    has_pose = lambda ds, idx: idx[ds.frames[["x", "y", "heading_deg"]].iloc[idx].notna().all(axis=1).to_numpy()]
    train_idx, test_idx = has_pose(train_ds, train_idx), has_pose(test_ds, test_idx)
    if len(train_idx) < 2 or len(test_idx) == 0:
        raise InputError(f"need at least 2 training frames and 1 test frame with poses, got {len(train_idx)} "
                         f"and {len(test_idx)}")
    route = TrainingRoute.from_frames(train_ds.frames.iloc[train_idx])
    images = np.concatenate([imgs for _, imgs in train_ds.iter_images(train_idx)])
    camera = test_ds.camera or Camera(images.shape[2], images.shape[1], 90.0)
    textons = shared_textons(specs, images, textons, seed)
    strategy = WindowStrategy(step_px=window_step_px)
    f = test_ds.frames
    out = []
    for spec in specs:
        model = build_model(spec, textons=textons).fit(images)
        chunks = test_ds.iter_images(test_idx, chunk_size=64)
        if progress is not None:
            chunks = progress(chunks, f"{spec.representation}/{spec.memory}", -(-len(test_idx) // 64))
        e = open_loop(model, route, chunks, f["x"].to_numpy(float), f["y"].to_numpy(float),
                      f["heading_deg"].to_numpy(float), camera, strategy)
        e.insert(0, "memory", spec.memory)
        e.insert(0, "representation", spec.representation)
        out.append(e)
    errors = pd.concat(out, ignore_index=True)
    info = {"train_frames": int(len(train_idx)), "test_frames": int(len(test_idx)), "camera": camera.to_dict(),
            "strategy": strategy.get_params(), "models": [s.to_dict() for s in specs]}
    return errors, summarise_open_loop(errors), info
