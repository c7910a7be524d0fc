"""Homing experiments: one trained model per spec, trials per strategy.

This is the library under ``famcli simulate homing``; models come from
:func:`famcli.model.build_model` (the one default policy: Infomax raw 16×12,
the fallback texton dictionary learned from the route's stored parts), are
trained on a route's views, and fly trials at a control rate (fixed, or
``auto`` from the measured step time). The stored part of each view is the
spec's crop (the thesis: the centre third of a 90° view).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from famcli.camera import Camera
from famcli.infra.errors import InputError, ParameterError
from famcli.features import crop as crops
from famcli.homing.trial import (
    HomingParams, TrainingRoute, measure_step_time_s, rate_from_step_time_hz, run_trials, summarise_trials,
    training_views,
)
from famcli.model import ModelSpec, build_model, fallback_textons

__all__ = ["HomingRun", "simulate_homing", "resolve_route", "shared_textons", "THESIS_RATES_HZ", "check_rates",
           "check_training_views"]

#: The control rates the thesis reports for its closed-loop runs in SmartUAV (§VII, Fig. 18's text): texton
#: matching "at approximately 1Hz" (all patches of every frame), raw pixels "approximately 5Hz", HSV
#: "approximately 20Hz". The thesis gives no rate for edges (it flies no edges).
THESIS_RATES_HZ: dict[str, float] = {"raw": 5.0, "textons": 1.0, "hsv": 20.0}


def _check_rate_value(value, where: str) -> float | str:
    if isinstance(value, str) and value == "auto":
        return value
    try:
        rate = float(value)
    except (TypeError, ValueError):
        raise ParameterError("rate", f"rate {where}{value!r} is not a number of Hz or 'auto'") from None
    if not (np.isfinite(rate) and rate > 0):
        raise ParameterError("rate", f"rate {where}{value!r} must be a positive, finite number of Hz")
    return rate


def check_rates(rate, representations: Sequence[str]) -> dict[str, float | str]:
    """The control rate of each representation: ``rate`` (Hz, ``"auto"``, or a mapping name → Hz or ``"auto"``).

    Raises
    ------
    ParameterError
        (``rate``) a rate that is not positive and finite, or a mapping that names no rate for one of
        ``representations`` (rates of representations not flown are ignored).
    """
    if isinstance(rate, Mapping):
        rates = {str(k): _check_rate_value(v, f"of {k} ") for k, v in rate.items()}
        missing = [r for r in dict.fromkeys(representations) if r not in rates]
        if missing:
            raise ParameterError("rate", f"rate gives no rate for {', '.join(missing)} (it names "
                                         f"{', '.join(rates) or 'none'}); add {missing[0]}=HZ")
        return {r: rates[r] for r in dict.fromkeys(representations)}
    value = _check_rate_value(rate, "")
    return {r: value for r in dict.fromkeys(representations)}


def shared_textons(specs: Sequence[ModelSpec], images: np.ndarray, textons=None, seed: int = 0):
    """The dictionary every texton spec shares: ``textons`` if given, else the fallback one learned from the
    crop of ``images`` (the first texton spec's crop), else None when no spec needs one."""
    wanted = [s for s in specs if s.representation == "textons"]
    if textons is not None or not wanted:
        return textons
    return fallback_textons(crops.apply(images, wanted[0].crop), seed=seed)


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

    def to_frame(self) -> pd.DataFrame:
        """The trials as a tidy DataFrame, one row per trial (a copy of :attr:`trials`: ``trials.csv``'s rows).

        Columns: the model (``representation``, ``memory``, ``strategy``), ``trial``, and its metrics
        with units in the names (``final_distance_m``, ``min_distance_m``, ``path_length_m``, …).
        """
        return self.trials.copy()


def check_training_views(vectors: np.ndarray, representation: str, n_views: int) -> None:
    """Refuse a route whose training views are all empty (all zeros) or all the same for a representation.

    As ``build-memory`` refuses all-zero vectors (:func:`famcli.frames.check_vectors_informative`); here the
    same vectors everywhere are refused too (``build-memory`` warns), since every window would score alike and the trial's outcome
    would be the strategy's tie rule, not homing.
    """
    what = f"every {representation} vector of the {n_views} training views of the route"
    tie = "so every heading would score alike and a homing \"success\" would be the tie rule's, not familiarity's"
    if not vectors.any():
        raise InputError(f"{what} is empty (all zeros): the world shows nothing {representation} sees "
                         f"(build-memory refuses such vectors too), {tie}")
    if len(vectors) > 1 and not (vectors != vectors[0]).any():
        raise InputError(f"{what} is the same: the world looks alike from every pose, {tie}")


def _key(spec: ModelSpec, strategy_name: str) -> str:
    return f"{spec.representation}/{spec.memory}/{strategy_name}"


def simulate_homing(
    world,
    route: TrainingRoute,
    camera: Camera,
    specs: Sequence[ModelSpec],
    strategy,
    params: HomingParams,
    rate: float | str | Mapping[str, float | str] = 5.0,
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
    rate : float, "auto", or mapping
        Control rate in Hz, or ``"auto"``: ``1 / (t_step · cpu_scale)`` with
        t_step the median measured compute time of a step of that model on this
        machine, clipped to ``max_rate_hz``; or a mapping representation name →
        Hz or ``"auto"`` naming every representation of ``specs`` (e.g.
        :data:`THESIS_RATES_HZ`, the thesis's 1 / 5 / 20 Hz).
    n_trials, seed, jobs : int
        Trial k uses noise seed ``seed + k``; ``jobs`` parallel processes.
    textons : TextonDictionary, optional
        Shared dictionary for the textons representation (else the fallback one,
        :func:`famcli.model.fallback_textons`, learned from the training views' stored parts).
    progress : callable, optional
        Called with a short message per model.
    """
    rates_by_rep = check_rates(rate, [s.representation for s in specs])  # before any work
    t0 = time.perf_counter()
    views = training_views(world, route, camera, params.z_m)
    t_render = time.perf_counter() - t0
    textons = shared_textons(specs, views, textons, seed)
    trajectories, trials, rates, step_times, models = [], [], {}, {}, {}
    t_train = t_fly = 0.0
    # Every spec's training vectors are checked before any trial flies: a world that shows a representation
    # nothing would "succeed" by the window strategy's tie rule alone (straight ahead, the smallest turn).
    encoded = []
    for spec in specs:
        t1 = time.perf_counter()
        model = build_model(spec, textons=textons)
        X = model.encode(views)
        check_training_views(X, spec.representation, len(views))
        encoded.append((spec, model, X))
        t_train += time.perf_counter() - t1
    for spec, model, X in encoded:
        key = _key(spec, strategy.name)
        if progress:
            progress(f"training {spec.representation} / {spec.memory}")
        t1 = time.perf_counter()
        model.memory.fit(X)
        t2 = time.perf_counter()
        t_train += t2 - t1
        step_s = measure_step_time_s(world, model, strategy, route, camera, params.z_m)
        step_times[key] = step_s
        wanted = rates_by_rep[spec.representation]
        rate_hz = rate_from_step_time_hz(step_s, cpu_scale, max_rate_hz) if wanted == "auto" else float(wanted)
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
        c0, c1 = model.crop_bounds(views.shape[2])
        models[key] = {**model.get_params(), "spec": spec.to_dict(), "stored_views": int(len(views)),
                       "stored_part_px": [c1 - c0, int(views.shape[1])]}
    trials_df = pd.DataFrame(trials)
    traj_df = pd.concat(trajectories, ignore_index=True) if trajectories else pd.DataFrame()
    return HomingRun(route, traj_df, trials_df, summarise_trials(trials_df, params.stop_radius_m), rates, step_times,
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

    if world.is_recorded and len(np.unique(np.round(world.place_xy_m, 9), axis=0)) < 2:
        # One place gives a route of length 0, which make_route would report as a bad length_m.
        x, y = world.place_xy_m[0] if len(world.place_xy_m) else (float("nan"), float("nan"))
        raise InputError(f"world {world.dataset.root} has a single recorded place "
                         f"({x:g}, {y:g}) m: homing needs a route over several places (a recording with poses at "
                         "several positions)")
    if route_spec in ROUTE_KINDS:
        from famcli.routes import make_route

        bounds = world.bounds()
        if home is not None and bounds is not None:
            xmin, xmax, ymin, ymax = bounds
            if not (xmin <= home[0] <= xmax and ymin <= home[1] <= ymax):
                raise ParameterError("home", f"home {home[0]:g},{home[1]:g} is outside the world "
                                 f"(x [{xmin:g}, {xmax:g}], y [{ymin:g}, {ymax:g}] m)")
        if home is None or length_m is None:
            if bounds is None:
                raise ParameterError("home", f"world {world.name!r} has no bounds: give home (X,Y) and length_m")
            xmin, xmax, ymin, ymax = bounds
            if length_m is None:
                length_m = round(min(20.0, 0.6 * (xmax - xmin)), 2)
            if home is None:
                home = (xmin + 0.2 * (xmax - xmin), ymin + 0.5 * (ymax - ymin))
        r = make_route(route_spec, length_m=length_m, spacing_m=spacing_m, start_m=home, heading_deg=heading_deg,
                       turn_sigma_deg=turn_sigma_deg, seed=seed, bounds=bounds,
                       # keep off walls; a recorded world's bounds are its outermost places, usable as they are
                       margin_m=0.0 if world.is_recorded else 0.5)
        tr = TrainingRoute.from_route(r)
        source = {"kind": route_spec, "length_m": length_m, "spacing_m": spacing_m, "home_m": list(home),
                  "heading_deg": heading_deg, "turn_sigma_deg": turn_sigma_deg, "seed": seed,
                  "params": r.params}
    else:
        path = Path(route_spec)
        if path.is_dir():
            from famcli.dataset import Dataset

            ds = Dataset.read(path, check_images=False)
            try:
                tr = TrainingRoute.from_frames(ds.frames)
            except InputError as exc:
                raise InputError(f"route dataset {path}: {exc}") from None
            source = {"dataset": str(path), "frames": int(len(ds))}
        elif path.is_file() and path.suffix.lower() == ".csv":
            from famcli.routes import Route

            tr = TrainingRoute.from_route(Route.from_csv(path))
            source = {"csv": str(path)}
        else:
            raise ParameterError("route_spec", f"route {route_spec!r} is neither a route kind ({', '.join(ROUTE_KINDS)}), "
                             "a route CSV, nor a dataset folder")
    bounds = world.bounds()
    if bounds is not None and not world.is_recorded:
        xmin, xmax, ymin, ymax = bounds
        out = (tr.x_m < xmin) | (tr.x_m > xmax) | (tr.y_m < ymin) | (tr.y_m > ymax)
        if out.any():
            i = int(out.argmax())
            raise ParameterError("home", f"the route leaves the world at ({tr.x_m[i]:.2f}, {tr.y_m[i]:.2f}) m "
                             f"(bounds x [{xmin:g}, {xmax:g}], y [{ymin:g}, {ymax:g}]); "
                             "move home, shorten length_m or change heading_deg")
    return tr, source
