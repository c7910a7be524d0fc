"""Homing experiments: one trained memory per representation × memory, trials per strategy.

This is the library under ``famcli simulate homing`` and ``famcli simulate route``;
it builds representations and memories by name (lazily, from
:mod:`famcli.features` and :mod:`famcli.memory`), trains them on a route's
stored views, chooses the control rate (fixed, or ``auto`` from the measured
step time), and runs the trials.

Defaults follow the thesis (§VII): stored part = centre third of a 90° view;
Infomax with M = 200 novelty units and 500 epochs; raw pixels for Infomax
downscaled to 16×12 (192 inputs); perfect-memory raw pixels at the stored
part's own resolution.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np
import pandas as pd

from famcli.camera import Camera
from famcli.errors import InputError
from famcli.homing.strategies import FamiliarityModel, stored_part
from famcli.homing.trial import (
    HomingParams, TrainingRoute, measure_step_time_s, rate_from_step_time_hz, run_trials, summarise_trials,
    training_views,
)

__all__ = ["ModelSpec", "build_model", "HomingRun", "simulate_homing", "resolve_route", "INFOMAX_RAW_SIZE"]

INFOMAX_RAW_SIZE = (16, 12)
MEMORY_KINDS = ("perfect", "infomax")


@dataclass
class ModelSpec:
    """How to build one familiarity model (all JSON-serialisable)."""

    representation: str
    memory: str = "perfect"
    raw_size: tuple[int, int] | None = None
    patches_per_image: int | None = 2000
    n_novelty: int = 200
    epochs: int = 500
    learning_rate: float = 1e-3
    seed: int = 0


def _representation(spec: ModelSpec, textons=None, training_images=None):
    from famcli.features.base import make_representation

    name = spec.representation
    if name == "raw":
        size = spec.raw_size if spec.raw_size is not None else (INFOMAX_RAW_SIZE if spec.memory == "infomax" else None)
        return make_representation("raw", size=tuple(size) if size else None)
    if name == "textons":
        if textons is None:
            if training_images is None:
                raise InputError("textons need a dictionary (--textons DICT.npz) or training views to learn one from")
            from famcli.features.textons import TextonDictionary

            textons = TextonDictionary(n_textons=50, patch_size=5, random_state=spec.seed).fit(training_images)
        params = {"dictionary": textons}
        if spec.patches_per_image is not None:
            params["patches_per_image"] = spec.patches_per_image
        try:
            return make_representation("textons", random_state=spec.seed, **params)
        except TypeError:  # a textons representation without a seed parameter
            return make_representation("textons", **params)
    return make_representation(name)


def _memory(spec: ModelSpec):
    if spec.memory == "perfect":
        from famcli.memory.perfect import PerfectMemory

        return PerfectMemory()
    if spec.memory == "infomax":
        from famcli.memory.infomax import Infomax

        return Infomax(n_novelty=spec.n_novelty, epochs=spec.epochs, learning_rate=spec.learning_rate,
                       random_state=spec.seed)
    raise InputError(f"unknown memory {spec.memory!r} (known: {', '.join(MEMORY_KINDS)})")


def build_model(spec: ModelSpec, textons=None, training_images=None) -> FamiliarityModel:
    """An unfitted :class:`FamiliarityModel` for a spec (textons learned from ``training_images`` if no dictionary)."""
    return FamiliarityModel(_representation(spec, textons, training_images), _memory(spec))


@dataclass
class HomingRun:
    """Everything ``simulate homing`` writes."""

    route: TrainingRoute
    trajectories: pd.DataFrame
    trials: pd.DataFrame
    table: pd.DataFrame
    rates_hz: dict[str, float]
    step_times_s: dict[str, float]
    timings_s: dict[str, float] = field(default_factory=dict)
    models: dict[str, dict[str, Any]] = field(default_factory=dict)


def _key(spec: ModelSpec, strategy_name: str) -> str:
    return f"{spec.representation}/{spec.memory}/{strategy_name}"


def simulate_homing(
    world,
    route: TrainingRoute,
    camera: Camera,
    specs: Sequence[ModelSpec],
    strategy,
    params: HomingParams,
    rate: float | str = 5.0,
    cpu_scale: float = 1.0,
    max_rate_hz: float = 20.0,
    n_trials: int = 1,
    seed: int = 0,
    jobs: int = 1,
    textons=None,
    progress: Callable[[str], None] | None = None,
) -> HomingRun:
    """Train one model per spec on the route and fly ``n_trials`` homing trials with each.

    Parameters
    ----------
    world : World
    route : TrainingRoute
    camera : Camera
    specs : sequence of ModelSpec
    strategy : WindowStrategy or ScanStrategy
    params : HomingParams
        ``params.rate_hz`` is replaced per model by ``rate``.
    rate : float or "auto"
        Control rate in Hz, or ``"auto"``: ``1 / (t_step · cpu_scale)`` with
        t_step the median measured compute time of a step of that model on this
        machine, clipped to ``max_rate_hz``.
    n_trials, seed, jobs : int
        Trial k uses noise seed ``seed + k``; ``jobs`` parallel processes.
    textons : TextonDictionary, optional
        Shared dictionary for the textons representation (else learned from the
        training views, seeded).
    progress : callable, optional
        Called with a short message per model.
    """
    t0 = time.perf_counter()
    views = training_views(world, route, camera, params.z_m)
    t_render = time.perf_counter() - t0
    crop = getattr(strategy, "crop", "centre-third")
    stored = np.ascontiguousarray(stored_part(views, crop))
    if textons is None and any(s.representation == "textons" for s in specs):
        from famcli.features.textons import TextonDictionary

        # A quick dictionary (one k-means start, 1000 patches per view); pass a trained one for real work.
        textons = TextonDictionary(n_textons=50, patch_size=5, patches_per_image=1000, n_init=1,
                                   random_state=seed).fit(stored)
    trajectories, trials, rates, step_times, models = [], [], {}, {}, {}
    t_train = t_fly = 0.0
    for spec in specs:
        key = _key(spec, strategy.name)
        if progress:
            progress(f"training {spec.representation} / {spec.memory}")
        t1 = time.perf_counter()
        model = build_model(spec, textons=textons).fit(stored)
        t2 = time.perf_counter()
        t_train += t2 - t1
        step_s = measure_step_time_s(world, model, strategy, route, camera, params.z_m)
        step_times[key] = step_s
        rate_hz = rate_from_step_time_hz(step_s, cpu_scale, max_rate_hz) if rate == "auto" else float(rate)
        rates[key] = rate_hz
        p = HomingParams(**{**params.__dict__, "rate_hz": rate_hz})
        if progress:
            progress(f"homing {spec.representation} / {spec.memory} at {rate_hz:.3g} Hz, {n_trials} trial(s)")
        labels = {"representation": spec.representation, "memory": spec.memory, "strategy": strategy.name}
        results = run_trials(world, model, strategy, route, camera, p, n_trials=n_trials, seed=seed, jobs=jobs,
                             labels=labels)
        t_fly += time.perf_counter() - t2
        trajectories += [r.trajectory for r in results]
        trials += [r.row for r in results]
        models[key] = {"representation": model.representation.get_params() if hasattr(model.representation, "get_params") else {},
                       "memory": spec.memory, "stored_views": int(len(stored)), "stored_part_px": list(stored.shape[1:3][::-1])}
    trials_df = pd.DataFrame(trials)
    traj_df = pd.concat(trajectories, ignore_index=True) if trajectories else pd.DataFrame()
    return HomingRun(route, traj_df, trials_df, summarise_trials(trials_df), rates, step_times,
                     {"render_training_views": t_render, "train": t_train, "homing": t_fly}, models)


def resolve_route(route_spec: str, world, length_m=None, spacing_m: float = 0.25, home=None, heading_deg: float = 0.0,
                  turn_sigma_deg: float = 15.0, seed: int = 0):
    """The training route for a ``--route`` value, checked against the world.

    ``route_spec`` is a route kind (generated with :func:`famcli.routes.make_route`
    inside the world's bounds: home at ``home`` or 20 % into the world, length
    ``length_m`` or min(20 m, 0.6 × the world's x extent)), a route CSV, or a
    dataset folder with poses (:meth:`TrainingRoute.from_frames`).

    Returns
    -------
    route : TrainingRoute
    source : dict
        How the route was made (recorded in run.json).
    """
    from pathlib import Path

    from famcli.routes import ROUTE_KINDS

    if route_spec in ROUTE_KINDS:
        from famcli.routes import make_route

        bounds = world.bounds()
        if home is not None and bounds is not None:
            xmin, xmax, ymin, ymax = bounds
            if not (xmin <= home[0] <= xmax and ymin <= home[1] <= ymax):
                raise InputError(f"--home {home[0]:g},{home[1]:g} is outside the world "
                                 f"(x [{xmin:g}, {xmax:g}], y [{ymin:g}, {ymax:g}] m)")
        if home is None or length_m is None:
            if bounds is None:
                raise InputError(f"world {world.name!r} has no bounds: give --home X,Y and --route-length-m")
            xmin, xmax, ymin, ymax = bounds
            if length_m is None:
                length_m = round(min(20.0, 0.6 * (xmax - xmin)), 2)
            if home is None:
                home = (xmin + 0.2 * (xmax - xmin), ymin + 0.5 * (ymax - ymin))
        r = make_route(route_spec, length_m=length_m, spacing_m=spacing_m, start_m=home, heading_deg=heading_deg,
                       turn_sigma_deg=turn_sigma_deg, seed=seed, bounds=bounds,
                       # keep off walls; a recorded world's bounds are its outermost places, usable as they are
                       margin_m=0.0 if hasattr(world, "lookup") else 0.5)
        tr = TrainingRoute.from_route(r)
        source = {"kind": route_spec, "length_m": length_m, "spacing_m": spacing_m, "home_m": list(home),
                  "heading_deg": heading_deg, "turn_sigma_deg": turn_sigma_deg, "seed": seed,
                  "params": getattr(r, "params", {})}
    else:
        path = Path(route_spec)
        if path.is_dir():
            from famcli.dataset import Dataset

            ds = Dataset.read(path, check_images=False)
            try:
                tr = TrainingRoute.from_frames(ds.frames)
            except ValueError as exc:
                raise InputError(f"route dataset {path}: {exc}") from None
            source = {"dataset": str(path), "frames": int(len(ds))}
        elif path.is_file() and path.suffix.lower() == ".csv":
            from famcli.routes import Route

            tr = TrainingRoute.from_route(Route.from_csv(path))
            source = {"csv": str(path)}
        else:
            raise InputError(f"--route {route_spec!r} is neither a route kind ({', '.join(ROUTE_KINDS)}), "
                             "a route CSV, nor a dataset folder")
    bounds = world.bounds()
    if bounds is not None and not hasattr(world, "lookup"):
        xmin, xmax, ymin, ymax = bounds
        out = (tr.x_m < xmin) | (tr.x_m > xmax) | (tr.y_m < ymin) | (tr.y_m > ymax)
        if out.any():
            i = int(out.argmax())
            raise InputError(f"the route leaves the world at ({tr.x_m[i]:.2f}, {tr.y_m[i]:.2f}) m "
                             f"(bounds x [{xmin:g}, {xmax:g}], y [{ymin:g}, {ymax:g}]); "
                             "use --home, --route-length-m or --route-heading-deg")
    return tr, source
