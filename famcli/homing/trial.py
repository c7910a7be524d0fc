"""Closed-loop homing trials (thesis §VII, Baddeley et al. 2012 §III; docs/architecture.md §6).

A route is learned with the camera facing the homing direction (the thesis flies
backwards at 0.5 m/s, camera facing home, and stores the centre third of each
90° view). Homing starts at the route's far end (optionally offset), flies
forward at a constant speed and sets its heading at a control rate from
familiarity (:mod:`famcli.homing.strategies`), with a turn-rate limit, heading
noise, a stop radius around home and a step budget.

Conventions: a :class:`TrainingRoute` is ordered from home (index 0) outwards;
``view_heading_deg`` is the camera heading of each training view (facing home).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import pandas as pd

from famcli.infra.blas import one_blas_thread
from famcli.angles import wrap_deg
from famcli.camera import Camera
from famcli.infra.errors import InputError, ParameterError
from famcli.homing.agent import AgentState, step_agent
from famcli.model import FamiliarityModel

__all__ = [
    "TrainingRoute",
    "HomingParams",
    "TrialResult",
    "distance_to_polyline_m",
    "nearest_on_polyline_m",
    "route_flown_share",
    "SUCCESS_RADII_M",
    "ROUTE_CORRIDOR_M",
    "training_views",
    "run_trial",
    "run_trials",
    "measure_step_time_s",
    "rate_from_step_time_hz",
    "recorded_area_limit_m",
    "check_start",
    "summarise_trials",
    "wilson_interval",
    "TRAJECTORY_COLUMNS",
    "TRIAL_COLUMNS",
]

TRAJECTORY_COLUMNS = ("trial", "representation", "memory", "strategy", "step", "t", "x", "y", "heading_deg", "familiarity")
TRIAL_COLUMNS = (
    "trial", "seed", "representation", "memory", "strategy", "rate_hz", "success", "failure", "steps",
    "final_distance_m", "min_distance_m", "path_length_m", "mean_route_distance_m", "route_flown_share",
    "max_lookup_distance_m",
    "render_ms", "encode_ms", "score_ms", "decide_ms",
)


#: Stop radii a homing summary reports success at (metres): a trial has reached home within r when it came
#: that close (its closest approach); radii below the run's own stop radius cannot be told and are left out.
SUCCESS_RADII_M = (0.5, 1.0, 2.0)
#: A trajectory point counts towards the share of the route flown only within this distance of the route, metres.
ROUTE_CORRIDOR_M = 2.0

#: Largest step budget derived from speed, rate and route length (a typo in --speed must not hang).
MAX_DERIVED_STEPS = 1_000_000


@dataclass
class TrainingRoute:
    """Route points from home (index 0) outwards, with the training views' camera headings.

    Attributes
    ----------
    x_m, y_m : numpy.ndarray
        Positions (metres).
    view_heading_deg : numpy.ndarray
        Camera heading of the training view at each point: facing the homing
        direction (towards index 0).
    """

    x_m: np.ndarray
    y_m: np.ndarray
    view_heading_deg: np.ndarray

    def __post_init__(self) -> None:
        self.x_m = np.asarray(self.x_m, dtype=float)
        self.y_m = np.asarray(self.y_m, dtype=float)
        self.view_heading_deg = wrap_deg(np.asarray(self.view_heading_deg, dtype=float))
        if not (self.x_m.shape == self.y_m.shape == self.view_heading_deg.shape) or self.x_m.ndim != 1:
            raise ParameterError("x_m", "route x, y and heading must be 1-D arrays of one length")
        if len(self.x_m) < 2:
            raise ParameterError("x_m", "a route needs at least two points")

    @classmethod
    def from_travel(cls, x_m, y_m, travel_heading_deg) -> "TrainingRoute":
        """A route flown outwards from home (travel direction given): views face back (+180°)."""
        return cls(x_m, y_m, np.asarray(travel_heading_deg, dtype=float) + 180.0)

    @classmethod
    def from_route(cls, route) -> "TrainingRoute":
        """From a :class:`famcli.routes.Route` (``x_m``, ``y_m``, ``heading_deg`` of travel from home)."""
        return cls.from_travel(route.x_m, route.y_m, route.heading_deg)

    @classmethod
    def from_frames(cls, frames: pd.DataFrame) -> "TrainingRoute":
        """From a recorded traversal (dataset frames with x, y, heading_deg, in recording order).

        Home is the end the recorded camera faced: if the camera mostly looked
        along the direction of travel (mean cosine > 0), home is the last frame,
        else (the thesis's backward flight) the first.
        """
        f = frames.dropna(subset=["x", "y", "heading_deg"])
        if len(f) < 2:
            raise InputError("the route needs at least two frames with x, y and heading_deg")
        x, y, h = (f[c].to_numpy(float) for c in ("x", "y", "heading_deg"))
        travel_rad = np.arctan2(np.diff(y), np.diff(x))
        moved = np.hypot(np.diff(x), np.diff(y)) > 1e-9
        cos = np.cos(travel_rad[moved] - np.radians(h[:-1][moved]))
        forward = bool(cos.mean() > 0) if cos.size else True
        if forward:
            x, y, h = x[::-1], y[::-1], h[::-1]
        return cls(x, y, h)

    @property
    def cumulative_m(self) -> np.ndarray:
        """Distance along the route from home at each point."""
        return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(self.x_m), np.diff(self.y_m)))])

    @property
    def length_m(self) -> float:
        return float(self.cumulative_m[-1])

    @property
    def home_m(self) -> tuple[float, float]:
        return float(self.x_m[0]), float(self.y_m[0])

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame({"x": self.x_m, "y": self.y_m, "view_heading_deg": self.view_heading_deg,
                             "distance_m": self.cumulative_m})


def nearest_on_polyline_m(px, py, rx, ry) -> tuple[np.ndarray, np.ndarray]:
    """Distance of each point (px, py) to the polyline through (rx, ry), and where along it the nearest point lies.

    Parameters
    ----------
    px, py : array_like (n,)
    rx, ry : array_like (m,), m >= 2

    Returns
    -------
    distance_m : numpy.ndarray (n,)
        Distance to the nearest point of the polyline.
    arc_m : numpy.ndarray (n,)
        Distance along the polyline from (rx[0], ry[0]) to that nearest point (the first one on ties).
    """
    rx, ry = np.asarray(rx, float), np.asarray(ry, float)
    p = np.stack([np.asarray(px, float), np.asarray(py, float)], axis=-1)[:, None, :]  # (n,1,2)
    a = np.stack([rx[:-1], ry[:-1]], axis=-1)[None]  # (1,m-1,2)
    b = np.stack([rx[1:], ry[1:]], axis=-1)[None]
    ab = b - a
    seg_len2 = (ab ** 2).sum(-1)
    s = np.clip(((p - a) * ab).sum(-1) / np.maximum(seg_len2, 1e-300), 0.0, 1.0)
    closest = a + s[..., None] * ab
    d = np.sqrt(((p - closest) ** 2).sum(-1))  # (n, m-1)
    k = d.argmin(axis=1)
    rows = np.arange(d.shape[0])
    start_m = np.concatenate([[0.0], np.cumsum(np.sqrt(seg_len2[0]))])[:-1]
    return d[rows, k], start_m[k] + s[rows, k] * np.sqrt(seg_len2[0, k])


def distance_to_polyline_m(px, py, rx, ry) -> np.ndarray:
    """Distance of each point (px, py) to the polyline through (rx, ry), vectorised (m >= 2 points)."""
    return nearest_on_polyline_m(px, py, rx, ry)[0]


def route_flown_share(px, py, route: "TrainingRoute", corridor_m: float = ROUTE_CORRIDOR_M) -> float:
    """How much of the route a homing flight covered, from its far end towards home: 0 (none) to 1 (all).

    ``1 − s_min / L``, where L is the route's length and s_min the smallest distance from home, along the
    route, of the route point nearest to any trajectory point that lies within ``corridor_m`` of the route (a
    flight that left the route is not credited with the parts it only passed at a distance). 0 when no point
    is that close. The thesis judges its Figs. 18–20 by eye ("all get about halfway"); this is that reading
    as a number.
    """
    d, arc = nearest_on_polyline_m(px, py, route.x_m, route.y_m)
    near = d <= corridor_m
    if not near.any() or route.length_m <= 0:
        return 0.0
    return float(np.clip(1.0 - arc[near].min() / route.length_m, 0.0, 1.0))


@dataclass
class HomingParams:
    """Parameters of the homing loop (units in the names).

    ``rate_hz`` is the control rate (one view and one heading decision per
    step, ``dt = 1 / rate_hz``). The step budget is ``max_steps`` if given,
    else enough steps to fly ``budget_factor`` times the route length.

    Heading noise is one of two models (at most one non-zero): ``noise_deg``, σ per control step
    (Baddeley et al.), so a faster loop gets more draws per second; or ``noise_deg_per_sqrt_s``, a
    heading random walk of σ·√t after t seconds whatever the rate (σ·√dt per step).
    """

    speed_m_s: float = 0.5
    rate_hz: float = 5.0
    max_turn_rate_deg_s: float = 90.0
    noise_deg: float = 0.0
    noise_deg_per_sqrt_s: float = 0.0
    stop_radius_m: float = 0.5
    max_steps: int | None = None
    budget_factor: float = 2.0
    start_offset_m: tuple[float, float] = (0.0, 0.0)
    heading_offset_deg: float = 0.0
    z_m: float = 1.0
    max_lookup_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("noise_deg", "noise_deg_per_sqrt_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ParameterError(name, f"{name} must be a finite number >= 0, got {value}")
        if self.noise_deg > 0 and self.noise_deg_per_sqrt_s > 0:
            raise ParameterError("noise_deg_per_sqrt_s", "give one heading-noise model: noise_deg (per step) or "
                                                         "noise_deg_per_sqrt_s (per unit time), not both")

    def step_noise_deg(self) -> float:
        """σ of the heading noise drawn once per control step, degrees."""
        if self.noise_deg_per_sqrt_s > 0:
            return self.noise_deg_per_sqrt_s * math.sqrt(1.0 / self.rate_hz)
        return self.noise_deg

    def steps_for(self, route_length_m: float) -> int:
        """The step budget; a derived budget over :data:`MAX_DERIVED_STEPS` is refused (give ``--max-steps``)."""
        if self.max_steps is not None:
            return int(self.max_steps)
        steps = math.ceil(self.budget_factor * route_length_m / (self.speed_m_s / self.rate_hz))
        if steps > MAX_DERIVED_STEPS:
            raise ParameterError(
                "max_steps",
                f"flying {self.budget_factor:g} × the {route_length_m:.1f} m route at {self.speed_m_s:g} m/s and "
                f"{self.rate_hz:g} Hz takes {steps:.3g} steps (more than {MAX_DERIVED_STEPS:,}): raise speed_m_s, "
                "lower rate_hz or give max_steps")
        return int(steps)


@dataclass
class TrialResult:
    """Metrics of one trial (one row of trials.csv) and its trajectory."""

    row: dict[str, Any]
    trajectory: pd.DataFrame = field(repr=False)


def training_views(world, route: TrainingRoute, camera: Camera, z_m: float = 1.0) -> np.ndarray:
    """Render the training views along the route, camera facing home: (n, h, w, 3)."""
    poses = np.stack([route.x_m, route.y_m, np.full_like(route.x_m, z_m), route.view_heading_deg], axis=1)
    return world.views(poses, camera)


def _lookup_distance_m(world, x_m: float, y_m: float, heading_deg: float) -> float | None:
    if not world.is_recorded:
        return None
    return float(world.lookup(x_m, y_m, heading_deg)[1])


def recorded_area_limit_m(world) -> float | None:
    """How far from the nearest recorded place a recorded world still counts as "inside", metres.

    The median distance between neighbouring recorded places (the grid
    spacing; 1 m for a single place); None for worlds that render every pose.
    """
    if not world.is_recorded:
        return None
    xy = np.asarray(world.place_xy_m, dtype=float)
    if len(xy) < 2:
        return 1.0
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    np.fill_diagonal(d, np.inf)
    return float(np.median(d.min(axis=1)))


def check_start(route: TrainingRoute, params: HomingParams) -> None:
    """Refuse a trial that would succeed before its first step: the start lies within the stop radius.

    The start is the route's far end moved by ``params.start_offset_m``; home is
    the route's first point.
    """
    hx, hy = route.home_m
    sx = float(route.x_m[-1] + params.start_offset_m[0])
    sy = float(route.y_m[-1] + params.start_offset_m[1])
    d = math.hypot(sx - hx, sy - hy)
    if d <= params.stop_radius_m:
        raise ParameterError(
            "stop_radius_m",
            f"the start ({sx:.2f}, {sy:.2f}) m (the route's far end, moved by the start offset) is {d:.2f} m from "
            f"home ({hx:.2f}, {hy:.2f}) m, within stop_radius_m {params.stop_radius_m:g} m: every trial would "
            f"succeed without a step (the route is {route.length_m:.2f} m long); use a longer route or a smaller "
            "stop radius")


def _outside(bounds, x_m: float, y_m: float) -> bool:
    if bounds is None:
        return False
    xmin, xmax, ymin, ymax = bounds
    return not (xmin <= x_m <= xmax and ymin <= y_m <= ymax)


def run_trial(
    world,
    model: FamiliarityModel,
    strategy,
    route: TrainingRoute,
    camera: Camera,
    params: HomingParams,
    seed: int = 0,
    trial: int = 0,
    labels: dict[str, str] | None = None,
) -> TrialResult:
    """Fly one homing trial; failures (budget, leaving the world) end the trial, never raise.

    Parameters
    ----------
    world : famcli.worlds.base.World
        Renders views. A world with ``lookup`` (the recorded world) ends the
        trial once the nearest recorded place is farther than
        ``params.max_lookup_m`` (default :func:`recorded_area_limit_m`); any
        other world with ``bounds()`` ends it when the agent leaves them.
    model : FamiliarityModel
        Already trained (``model.fit(training_views(...))``).
    strategy : WindowStrategy or ScanStrategy
    route : TrainingRoute
    camera : Camera
    params : HomingParams
    seed : int
        Seed of the heading noise.
    trial : int
        Trial number (recorded).
    labels : dict
        ``representation``, ``memory``, ``strategy`` labels for the outputs.
    """
    # Per-step matrices are small: one BLAS thread is fastest and leaves cores to parallel trials.
    with one_blas_thread():
        return _run_trial(world, model, strategy, route, camera, params, seed, trial, labels)


def _run_trial(world, model, strategy, route, camera, params, seed, trial, labels) -> TrialResult:
    labels = {"representation": "", "memory": "", "strategy": strategy.name, **(labels or {})}
    rng = np.random.default_rng(seed)
    dt_s = 1.0 / params.rate_hz
    step_noise_deg = params.step_noise_deg()
    hx, hy = route.home_m
    state = AgentState(float(route.x_m[-1] + params.start_offset_m[0]), float(route.y_m[-1] + params.start_offset_m[1]),
                       wrap_deg(float(route.view_heading_deg[-1]) + params.heading_offset_deg))
    # A recorded world's bounds are its places' extent; its own limit is the lookup distance.
    bounds = None if world.is_recorded else world.bounds()
    max_lookup_allowed = params.max_lookup_m if params.max_lookup_m is not None else recorded_area_limit_m(world)
    max_steps = params.steps_for(route.length_m)
    model.reset_timings()
    render_s = 0.0
    decide_total_s = 0.0

    def look(offsets_deg: Sequence[float]) -> np.ndarray:
        nonlocal render_s
        t0 = time.perf_counter()
        poses = np.array([[state.x_m, state.y_m, params.z_m, wrap_deg(state.heading_deg + o)] for o in offsets_deg])
        views = world.views(poses, camera)
        render_s += time.perf_counter() - t0
        return views

    xs, ys, hs, ts, fam = [state.x_m], [state.y_m], [state.heading_deg], [0.0], [np.nan]
    failure, success, steps, max_lookup = "", False, 0, 0.0
    while True:
        if math.hypot(state.x_m - hx, state.y_m - hy) <= params.stop_radius_m:
            success = True
            break
        if _outside(bounds, state.x_m, state.y_m):
            failure = "left the world bounds"
            break
        d_lookup = _lookup_distance_m(world, state.x_m, state.y_m, state.heading_deg)
        if d_lookup is not None:
            max_lookup = max(max_lookup, d_lookup)
            if max_lookup_allowed is not None and d_lookup > max_lookup_allowed:
                failure = f"left the recorded area ({d_lookup:.2f} m from the nearest recorded place)"
                break
        if steps >= max_steps:
            failure = "step budget"
            break
        t0 = time.perf_counter()
        decision = strategy.decide(look, camera, model)
        decide_total_s += time.perf_counter() - t0
        state = step_agent(state, state.heading_deg + decision.yaw_deg, params.speed_m_s, dt_s,
                           params.max_turn_rate_deg_s, step_noise_deg, rng)
        steps += 1
        xs.append(state.x_m), ys.append(state.y_m), hs.append(state.heading_deg), ts.append(state.t_s)
        fam.append(decision.familiarity)

    xs_a, ys_a = np.asarray(xs), np.asarray(ys)
    dist_home = np.hypot(xs_a - hx, ys_a - hy)
    per_step_ms = 1000.0 / max(steps, 1)
    enc_s, score_s = model.timings_s["encode"], model.timings_s["score"]
    row = {
        "trial": trial, "seed": seed, **{k: labels[k] for k in ("representation", "memory", "strategy")},
        "rate_hz": params.rate_hz, "success": success, "failure": failure, "steps": steps,
        "final_distance_m": float(dist_home[-1]), "min_distance_m": float(dist_home.min()),
        "path_length_m": float(np.hypot(np.diff(xs_a), np.diff(ys_a)).sum()),
        "mean_route_distance_m": float(distance_to_polyline_m(xs_a, ys_a, route.x_m, route.y_m).mean()),
        "route_flown_share": route_flown_share(xs_a, ys_a, route),
        "max_lookup_distance_m": max_lookup if max_lookup_allowed is not None else np.nan,
        "render_ms": render_s * per_step_ms, "encode_ms": enc_s * per_step_ms, "score_ms": score_s * per_step_ms,
        "decide_ms": max(decide_total_s - render_s - enc_s - score_s, 0.0) * per_step_ms,
    }
    traj = pd.DataFrame({
        "trial": trial, **{k: labels[k] for k in ("representation", "memory", "strategy")},
        "step": np.arange(len(xs)), "t": ts, "x": xs, "y": ys, "heading_deg": hs, "familiarity": fam,
    }, columns=list(TRAJECTORY_COLUMNS))
    return TrialResult(row, traj)


def run_trials(world, model, strategy, route, camera, params, n_trials: int = 1, seed: int = 0,
               jobs: int = 1, labels: dict[str, str] | None = None) -> list[TrialResult]:
    """``n_trials`` trials; trial k uses noise seed ``seed + k``; ``jobs`` processes (joblib)."""
    from famcli.infra.limits import worker_count

    jobs = worker_count(jobs, n_trials)
    if jobs <= 1:
        return [run_trial(world, model, strategy, route, camera, params, seed + k, k, labels) for k in range(n_trials)]
    from joblib import Parallel, delayed

    return Parallel(n_jobs=jobs)(
        delayed(run_trial)(world, model, strategy, route, camera, params, seed + k, k, labels) for k in range(n_trials)
    )


def measure_step_time_s(world, model, strategy, route: TrainingRoute, camera: Camera, z_m: float = 1.0,
                        repeats: int = 5) -> float:
    """Median compute time of one control step (encode + score + decide, rendering excluded), seconds.

    Measured at the route's far end, after one warm-up step.
    """
    with one_blas_thread():
        return _measure_step_time_s(world, model, strategy, route, camera, z_m, repeats)


def _measure_step_time_s(world, model, strategy, route, camera, z_m, repeats) -> float:
    pose = (float(route.x_m[-1]), float(route.y_m[-1]), z_m, float(route.view_heading_deg[-1]))
    offsets = strategy.view_offsets_deg()
    views = world.views(np.array([[pose[0], pose[1], z_m, wrap_deg(pose[3] + o)] for o in offsets]), camera)
    samples = []
    for k in range(repeats + 1):
        t0 = time.perf_counter()
        strategy.decide(lambda _o: views, camera, model)
        if k:
            samples.append(time.perf_counter() - t0)
    return float(np.median(samples))


def rate_from_step_time_hz(step_time_s: float, cpu_scale: float = 1.0, max_rate_hz: float = 20.0,
                           min_rate_hz: float = 0.1) -> float:
    """The control rate a processor ``cpu_scale`` times slower could run: 1 / (t_step · scale), clipped.

    The upper clip (20 Hz, the thesis's HSV rate, by default) keeps steps of
    a fast representation from shrinking to nothing.
    """
    return float(np.clip(1.0 / max(step_time_s * cpu_scale, 1e-9), min_rate_hz, max_rate_hz))


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate ``successes / trials`` (no continuity correction).

    scipy's ``binomtest(...).proportion_ci(method="wilson")``; with no trials, (0, 1).
    """
    if trials <= 0:
        return 0.0, 1.0
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def reached_within(min_distance_m, radius_m: float, stop_radius_m: float) -> np.ndarray:
    """Which trials came within ``radius_m`` of home (closest approach ≤ radius); NaN where that cannot be told.

    A trial ends once it is within its stop radius, so whether it would have come closer is unknown: a
    radius below ``stop_radius_m`` is told only for trials that never stopped (their closest approach is known).
    """
    d = np.asarray(min_distance_m, dtype=float)
    reached = (d <= radius_m).astype(float)
    if radius_m < stop_radius_m:
        reached[d <= stop_radius_m] = np.nan
    return reached


def summarise_trials(trials: pd.DataFrame, stop_radius_m: float | None = None,
                     radii_m: Sequence[float] = SUCCESS_RADII_M) -> pd.DataFrame:
    """Success rate (with its 95 % Wilson interval) and distances per representation × memory × strategy (table.csv).

    With ``stop_radius_m`` (the run's), also the share of trials that came within each of ``radii_m`` at
    least as large as it (``within_{r}m`` and its Wilson interval): the same flights judged by other stop rules.
    """
    keys = ["representation", "memory", "strategy"]
    g = trials.groupby(keys, sort=False)
    out = g.agg(
        trials=("trial", "size"),
        success_rate=("success", "mean"),
        rate_hz=("rate_hz", "mean"),
        final_distance_m=("final_distance_m", "mean"),
        final_distance_sd_m=("final_distance_m", lambda s: float(s.std(ddof=1)) if len(s) > 1 else 0.0),
        min_distance_m=("min_distance_m", "mean"),
        path_length_m=("path_length_m", "mean"),
        mean_route_distance_m=("mean_route_distance_m", "mean"),
        route_flown_share=("route_flown_share", "mean"),
        steps=("steps", "mean"),
        step_ms=("encode_ms", "mean"),
    ).reset_index()
    out["step_ms"] = (g["encode_ms"].mean() + g["score_ms"].mean() + g["decide_ms"].mean()).to_numpy()
    ci = [wilson_interval(int(k), int(n)) for k, n in zip(g["success"].sum().to_numpy(), out["trials"])]
    out.insert(out.columns.get_loc("success_rate") + 1, "success_ci95_low", [c[0] for c in ci])
    out.insert(out.columns.get_loc("success_rate") + 2, "success_ci95_high", [c[1] for c in ci])
    if stop_radius_m is not None:
        for radius in (r for r in radii_m if r >= stop_radius_m):
            reached = pd.Series(reached_within(trials["min_distance_m"], radius, stop_radius_m), index=trials.index)
            k = reached.groupby([trials[c] for c in keys], sort=False).sum().to_numpy()
            name = f"within_{radius:g}m"
            out[f"{name}_rate"] = k / out["trials"].to_numpy()
            bounds = [wilson_interval(int(kk), int(n)) for kk, n in zip(k, out["trials"])]
            out[f"{name}_ci95_low"] = [b[0] for b in bounds]
            out[f"{name}_ci95_high"] = [b[1] for b in bounds]
    return out
