"""Closed-loop homing in the sports hall as thesis §VII flew it, replicated, and ablated one change at a time.

The thesis (§VII, Figs. 18–20) flies each representation once per route through SmartUAV's camera: a 90°
forward view; raw pixels scaled to 48×32 (the size of all its other simulated raw images, Table I), of which
the stored and matched third is 16×32; textons on all 5×5 patches of the 240×160 frame (the 36,816 patches of
its Fig. 5); HSV histograms of the frame; Infomax on raw pixels at 16×12 (§VII); 0.5 m/s; the best-matching
third of the view steers (the window rule); about 1 Hz for textons, 5 Hz for raw pixels, 20 Hz for HSV. It
names no heading noise and no stop rule: its runs "approximately reach the initial location", judged by eye.

So the study flies:

- ``thesis``: that setup, noise-free, one flight per model and route (the thesis's own experiment);
- ``replicated``: the same with heading noise per unit time (5°/√s, the drift of Baddeley's 5° per step at
  the texton loop's 1 Hz, the same at every rate), N trials with seeds shared by every setup, so that each
  outcome is a rate with a Wilson interval;
- ablations on the turns route (Fig. 18), perfect memory, each one change from ``replicated``: the camera
  famcli 0.1's report used, noise per control step, one rate for all, the photo room's texton dictionary or
  the fallback one, the hall without its photographs, a finer floor, raw pixels at 16×12; and ``famcli-0.1``,
  all of that report's settings at once, which must give back its numbers.

Success is judged at several radii from the same flights (a flight stops within ``stop_radius_m`` of home, so a
larger radius is told by its closest approach): the report's verdicts use 1 m, "approximately" home.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

__all__ = [
    "HomingSetup", "StudyPlan", "StudyResults", "study_setups", "fly", "run_study", "load_study", "load_trials", "summarise_study", "newcombe_interval",
    "VERDICT_RADIUS_M", "THESIS_HOME_M", "REPRESENTATIONS", "THESIS_HOMING", "thesis_outcome", "rate_verdict",
    "moved_by", "homing_summary", "homing_tables", "homing_headline",
]

#: Home of the thesis's routes (§VII: "starting at x = 4m and y = 12m, which are arbitrarily chosen").
THESIS_HOME_M = (4.0, 12.0)
#: famcli's hall has its origin at its centre; along −y is the one direction a 20 m route from (4, 12) fits.
ROUTE_HEADING_DEG = 270.0
ROUTE_LENGTH_M = 20.0
#: The radius the report's verdicts use: the thesis's "approximately reach the initial location".
VERDICT_RADIUS_M = 1.0
REPRESENTATIONS = ("raw", "textons", "hsv")


@dataclass(frozen=True)
class HomingSetup:
    """One way of flying the thesis's closed loop; every field a choice the thesis makes or leaves open.

    Sizes are (width, height) in pixels. ``raw_px`` is the perfect memory's raw size of the stored third of
    the view (the thesis's 48×32 frame gives 16×32); ``infomax_raw_px`` the Infomax network's (§VII: 16×12). A
    mushroom body (``mb``, beyond the thesis) sees the perfect memory's input, so the two compare on equal views.
    ``rate`` maps representation → Hz. ``textons`` is ``"scene"`` (the hall's own dictionary), ``"room"``
    (the photo room's) or ``"fallback"`` (learned from the route's stored views). ``world_options`` go to
    :func:`famcli.worlds.load_world`.
    """

    name: str
    label: str
    change: str = ""
    camera_px: tuple[int, int] = (240, 160)
    raw_px: tuple[int, int] = (16, 32)
    infomax_raw_px: tuple[int, int] = (16, 12)
    rate: Mapping[str, float] = field(default_factory=lambda: {"raw": 5.0, "textons": 1.0, "hsv": 20.0})
    noise_deg_per_sqrt_s: float = 0.0
    noise_deg_per_step: float = 0.0
    stop_radius_m: float = 0.5
    textons: str = "scene"
    world_options: tuple[tuple[str, object], ...] = ()
    memories: tuple[str, ...] = ("perfect", "infomax")
    routes: tuple[str, ...] = ("turns", "alternating", "half-circle")
    trials: int = 1
    representations: tuple[str, ...] = REPRESENTATIONS
    memory_params: tuple[tuple[str, object], ...] = ()  # constructor parameters of every memory flown

    def noise_text(self) -> str:
        if self.noise_deg_per_step:
            return f"{self.noise_deg_per_step:g}° per control step"
        if self.noise_deg_per_sqrt_s:
            return f"{self.noise_deg_per_sqrt_s:g}°/√s"
        return "none"

    def rate_text(self) -> str:
        return ", ".join(f"{r} {self.rate[r]:g} Hz" for r in REPRESENTATIONS if r in self.rate)

    def describe(self) -> dict:
        """The setup as run.json records it."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["rate"] = dict(self.rate)
        d["world_options"] = dict(self.world_options)
        d["memory_params"] = dict(self.memory_params)
        return json.loads(json.dumps(d, default=list))


@dataclass(frozen=True)
class StudyPlan:
    """How many flights: trials per replicated model, and whether the ablations run."""

    trials: int = 10
    ablations: tuple[str, ...] | str = "all"  # "all", or the names of the ablations to fly
    before_trials: int = 10  # famcli 0.1's report flew 10 trials per model: its setup is re-flown as it was
    routes: tuple[str, ...] = ("turns", "alternating", "half-circle")
    route_length_m: float = ROUTE_LENGTH_M


def study_setups(plan: StudyPlan) -> list[HomingSetup]:
    """The thesis's runs, their replication with noise, and the one-change ablations (module docstring)."""
    thesis = HomingSetup("thesis", "as the thesis flew it (no noise, one flight)", routes=plan.routes)
    rep = replace(thesis, name="replicated", label=f"replicated: {plan.trials} trial{'s' * (plan.trials != 1)}, heading noise 5°/√s",
                  noise_deg_per_sqrt_s=5.0, trials=plan.trials)
    setups = [thesis, rep]
    one = replace(rep, memories=("perfect",), routes=("turns",))
    old_camera = dict(camera_px=(64, 36), raw_px=(22, 36))  # famcli 0.1: raw at the camera's size, its third
    ablations = [
        replace(one, name="camera-64x36", label="camera 64×36", change="camera 64×36 (raw 22×36, textons on its "
                "60×32 = 1,920 patches, HSV on its pixels), as famcli 0.1's report", **old_camera),
        replace(one, name="noise-per-step", label="noise 5° per step", change="heading noise 5° per control step "
                "(Baddeley's, famcli 0.1's): a 20 Hz loop gets 20 draws a second, a 1 Hz loop one",
                noise_deg_per_sqrt_s=0.0, noise_deg_per_step=5.0),
        replace(one, name="rate-5hz", label="all at 5 Hz", change="every representation at 5 Hz (the thesis: HSV "
                "20 Hz, textons 1 Hz): does HSV home because it runs fast (§VIII)?",
                rate={"raw": 5.0, "textons": 5.0, "hsv": 5.0}),
        replace(one, name="textons-room", label="photo room's textons", change="the photo room's texton "
                "dictionary instead of the hall's", textons="room"),
        replace(one, name="textons-fallback", label="fallback textons", change="the texton dictionary learned "
                "from the route's own stored views (famcli's default without --textons)", textons="fallback"),
        replace(one, name="no-photographs", label="hall without photographs", change="the hall without the 10 "
                "framed photographs famcli hangs on its walls (the thesis describes none)",
                world_options=(("n_photos", 0),)),
        replace(one, name="floor-50px", label="floor 50 px/m", change="the hall's floor texture at 50 px/m "
                "instead of 20 (finer grain under the camera)", world_options=(("floor_px_per_m", 50.0),)),
        replace(one, name="raw-16x12", label="raw 16×12", change="the perfect memory's raw pixels at 16×12, "
                "the size the thesis gives its Infomax network (the other reading of its raw size)",
                raw_px=(16, 12)),
        replace(one, name="famcli-0.1", label="famcli 0.1's setup", change="all of famcli 0.1's report at once: "
                "camera 64×36, 5° per step, success within 1 m", noise_deg_per_sqrt_s=0.0, noise_deg_per_step=5.0,
                stop_radius_m=1.0, trials=plan.before_trials, memories=("perfect", "infomax"), **old_camera),
    ]
    return setups + [a for a in ablations if plan.ablations == "all" or a.name in plan.ablations]


def newcombe_interval(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float]:
    """95 % interval of p1 − p2 for two independent proportions (Newcombe 1998, method 10: hybrid Wilson score)."""
    from famcli.homing.trial import wilson_interval

    p1, p2 = k1 / n1, k2 / n2
    l1, u1 = wilson_interval(k1, n1)
    l2, u2 = wilson_interval(k2, n2)
    d = p1 - p2
    return d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2), d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)


def _specs(setup: HomingSetup):
    from famcli.model import ModelSpec

    specs = []
    for memory in setup.memories:
        for rep in setup.representations:
            params = {}
            if rep == "raw":
                params["size"] = tuple(setup.infomax_raw_px if memory == "infomax" else setup.raw_px)
            if rep == "textons":
                params["patches_per_image"] = None  # all patches of the frame (the thesis)
            specs.append(ModelSpec(rep, memory, representation_params=params, memory_params=dict(setup.memory_params),
                                   crop="centre-third", seed=0))
    return specs


def fly(setup: HomingSetup, route_kind: str, out: Path, textons: Mapping[str, Path | None], seed: int = 0,
        jobs: int = 2, route_length_m: float = ROUTE_LENGTH_M, figure: bool = False,
        progress: Callable[[str], None] | None = None) -> Path:
    """Fly one setup on one route in the sports hall; writes trials.csv, route.csv, run.json (and a figure) in ``out``.

    ``textons`` maps ``"scene"`` and ``"room"`` to dictionary files (``"fallback"`` needs none).
    """
    from famcli.infra.atomic import atomic_dir
    from famcli.camera import Camera
    from famcli.features.textons import TextonDictionary
    from famcli.homing.experiment import resolve_route, simulate_homing
    from famcli.homing.strategies import make_strategy
    from famcli.homing.trial import HomingParams
    from famcli.infra.provenance import write_run_json
    from famcli.worlds import load_world
    from famcli.worlds.base import camera_height_m

    world = load_world("sports-hall", **dict(setup.world_options))
    camera = Camera(setup.camera_px[0], setup.camera_px[1], 90.0)
    route, source = resolve_route(route_kind, world, route_length_m, 0.25, THESIS_HOME_M, ROUTE_HEADING_DEG, 15.0, seed)
    params = HomingParams(speed_m_s=0.5, rate_hz=5.0, noise_deg=setup.noise_deg_per_step,
                          noise_deg_per_sqrt_s=setup.noise_deg_per_sqrt_s, stop_radius_m=setup.stop_radius_m,
                          z_m=camera_height_m(world))
    dictionary_path = textons.get(setup.textons) if setup.textons != "fallback" else None
    dictionary = TextonDictionary.load(dictionary_path) if dictionary_path else None
    strategy = make_strategy("window")
    run = simulate_homing(world, route, camera, _specs(setup), strategy, params, rate=dict(setup.rate),
                          n_trials=setup.trials, seed=seed, jobs=jobs, textons=dictionary, progress=progress)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out, overwrite=False) as tmp:
        run.to_frame().to_csv(tmp / "trials.csv", index=False, float_format="%.6g")
        route.to_frame().to_csv(tmp / "route.csv", index=False, float_format="%.6g")
        if figure:
            from famcli.report.homing_figures import plot_homing_paths

            run.trajectories.to_csv(tmp / "trajectories.csv", index=False, float_format="%.5g")
            plot_homing_paths(route.x_m, route.y_m, run.trajectories, tmp / "homing.png",
                              stop_radius_m=setup.stop_radius_m, bounds=world.bounds(), dpi=90,
                              title=f"sports hall, {route_kind} route — {setup.label}")
        write_run_json(tmp, inputs={"world": "sports-hall", **({"textons": str(dictionary_path)} if dictionary_path
                                                               else {})},
                       parameters={"setup": setup.describe(), "world": world.describe(), "route": source,
                                   "camera": camera.to_dict(), "homing": params.__dict__, "models": run.models,
                                   "route_length_m": route.length_m, "seed": seed},
                       timings_s=run.timings_s, rates_hz=run.rates_hz, step_time_s=run.step_times_s)
    return out


def run_study(out: Path, plan: StudyPlan, textons: Mapping[str, Path | None], jobs: int = 2,
              progress: Callable[[str], None] | None = None) -> list[HomingSetup]:
    """Fly every setup of :func:`study_setups` on its routes into ``out/<setup>/<route>``."""
    setups = study_setups(plan)
    for setup in setups:
        for kind in setup.routes:
            if progress:
                progress(f"homing study: {setup.name}, {kind} route ({setup.trials} trial(s) per model)")
            fly(setup, kind, out / setup.name / kind, textons, jobs=jobs, route_length_m=plan.route_length_m,
                figure=setup.name in ("thesis", "replicated"))
    return setups


def load_trials(out: Path) -> pd.DataFrame:
    """Every flight of the study: trials.csv's rows with their ``setup``, ``route`` and the setup's ``stop_radius_m``."""
    parts = []
    for trials_csv in sorted(Path(out).glob("*/*/trials.csv")):
        t = pd.read_csv(trials_csv)
        setup = json.loads((trials_csv.parent / "run.json").read_text())["parameters"]["setup"]
        t.insert(0, "route", trials_csv.parent.name)
        t.insert(0, "setup", trials_csv.parent.parent.name)
        t["stop_radius_m"] = float(setup["stop_radius_m"])
        parts.append(t)
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def summarise_study(trials: pd.DataFrame, radii_m: Sequence[float] = (0.5, 1.0, 2.0)) -> pd.DataFrame:
    """One row per setup × route × representation × memory of :func:`load_trials`' flights: success within each
    radius, and the medians of the distances and of the share flown.

    ``k_{r}m`` counts the trials whose closest approach came within r metres of home (NaN where a radius below
    a setup's stop radius cannot be told); ``n`` is the trials.
    """
    from famcli.homing.trial import reached_within

    rows = []
    for (setup, route, rep, memory), g in trials.groupby(["setup", "route", "representation", "memory"], sort=False):
        row = {"setup": setup, "route": route, "representation": rep, "memory": memory,
               "n": int(len(g)), "rate_hz": float(g.rate_hz.iloc[0]),
               **{c: float(g[c].median()) for c in ("min_distance_m", "final_distance_m", "route_flown_share",
                                                     "mean_route_distance_m", "path_length_m")}}
        for r in radii_m:
            reached = reached_within(g.min_distance_m, r, float(g.stop_radius_m.iloc[0]))
            row[f"k_{r:g}m"] = float(np.nansum(reached)) if not np.isnan(reached).any() else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class StudyResults:
    """A flown study: its summary (:func:`summarise_study`), its setups, its folder and every flight."""

    table: pd.DataFrame
    setups: tuple[HomingSetup, ...]
    folder: Path
    trials: pd.DataFrame


def load_study(out: Path, radii_m: Sequence[float] = (0.5, 1.0, 2.0)) -> pd.DataFrame:
    """:func:`summarise_study` of the flights under ``out``."""
    return summarise_study(load_trials(out), radii_m)


# -- the report's homing section --------------------------------------------------------------------------

#: What the thesis reports for each closed-loop route (§VII and the captions of Figs. 18–20), per
#: representation and memory: its outcome ("home", "not home", or "rel" where it only compares methods).
THESIS_HOMING = {
    "turns": {
        "figure": 18,
        ("raw", "perfect"): ("not home", "diverges from the route, following its curvature (≈5 Hz)"),
        ("textons", "perfect"): ("home", "approximately reaches home, turns a little late (≈1 Hz)"),
        ("hsv", "perfect"): ("home", "approximately reaches home, turns too early, cuts the path (≈20 Hz)"),
        "infomax": ("rel", "slightly worse than the perfect memory, quite similar"),
    },
    "alternating": {
        "figure": 19,
        ("raw", "perfect"): ("rel", "as Fig. 18: less well than textons and HSV"),
        ("textons", "perfect"): ("rel", "as Fig. 18; slightly worse than HSV"),
        ("hsv", "perfect"): ("rel", "as Fig. 18; slightly better than textons"),
        ("textons", "infomax"): ("rel", "better than textons with a perfect memory"),
        "infomax": ("rel", "similar to the perfect memory"),
    },
    "half-circle": {
        "figure": 20,
        "perfect": ("not home", "no method reaches home; all get about halfway"),
        "infomax": ("not home", "no method reaches home; all get about halfway"),
    },
}

_REP_NAMES = {"raw": "raw pixels", "textons": "textons", "hsv": "HSV"}


def thesis_outcome(route: str, rep: str, memory: str) -> tuple[str, str]:
    """(outcome, words) the thesis gives one model on one route."""
    t = THESIS_HOMING.get(route, {})
    return t.get((rep, memory)) or t.get(memory) or ("", "not flown in the thesis")


def rate_verdict(k: int, n: int, outcome: str) -> str:
    """A thesis outcome (home / not home) against k of n trials home: yes, no, unclear, or — (only relative)."""
    from famcli.homing.trial import wilson_interval

    if outcome not in ("home", "not home"):
        return "—"
    lo, hi = wilson_interval(k, n)
    home = outcome == "home"
    if (lo > 0.5 and home) or (hi < 0.5 and not home):
        return "yes"
    if (hi < 0.5 and home) or (lo > 0.5 and not home):
        return "no"
    return "unclear"


def _row(df: pd.DataFrame, setup: str, route: str, rep: str, memory: str) -> pd.Series | None:
    g = df[(df.setup == setup) & (df.route == route) & (df.representation == rep) & (df.memory == memory)]
    return g.iloc[0] if len(g) else None


def _k(row: pd.Series, radius_m: float = VERDICT_RADIUS_M) -> int:
    return int(row[f"k_{radius_m:g}m"])


def _rate_cell(row: pd.Series, radius_m: float) -> str:
    from famcli.homing.trial import wilson_interval

    k = row[f"k_{radius_m:g}m"]
    if not np.isfinite(k):
        return "—"
    lo, hi = wilson_interval(int(k), int(row.n))
    return f"{int(k)}/{int(row.n)} ({lo:.0%}–{hi:.0%})"


def _delta_cell(row: pd.Series, base: pd.Series) -> str:
    k, n, kb, nb = _k(row), int(row.n), _k(base), int(base.n)
    lo, hi = newcombe_interval(k, n, kb, nb)
    mark = " **moves**" if lo > 0 or hi < 0 else ""
    return f"{k}/{n}; {k / n - kb / nb:+.0%} ({lo:+.0%} to {hi:+.0%}){mark}"


#: Setups that are not one change from the replicated one (the references, and famcli 0.1's whole setup).
_NOT_SINGLE_CHANGES = ("thesis", "replicated", "famcli-0.1")


def moved_by(df: pd.DataFrame, setups: Sequence[HomingSetup], rep: str, route: str = "turns",
             direction: int = 0) -> list[str]:
    """Labels (with k/n) of the one-change ablations whose success within 1 m differs from the replicated
    setup's (Newcombe interval excluding 0); ``direction`` +1 / −1 keeps only those that raise / lower it."""
    base = _row(df, "replicated", route, rep, "perfect")
    moved = []
    for s in setups:
        row = _row(df, s.name, route, rep, "perfect")
        if s.name in _NOT_SINGLE_CHANGES or row is None or base is None:
            continue
        lo, hi = newcombe_interval(_k(row), int(row.n), _k(base), int(base.n))
        if (lo > 0 and direction >= 0) or (hi < 0 and direction <= 0):
            moved.append(f"{s.label} ({_k(row)}/{int(row.n)})")
    return moved


def _against_thesis(df: pd.DataFrame) -> tuple[list[tuple], list[tuple]]:
    """(agree, disagree): (rep, route, k, n, thesis outcome) of each perfect-memory model the thesis calls home
    or not home, by :func:`rate_verdict` on the replicated trials (an unclear verdict is in neither)."""
    agree, disagree = [], []
    for route in THESIS_HOMING:
        for rep in REPRESENTATIONS:
            outcome, _ = thesis_outcome(route, rep, "perfect")
            row = _row(df, "replicated", route, rep, "perfect")
            if row is None or outcome not in ("home", "not home"):
                continue
            verdict = rate_verdict(_k(row), int(row.n), outcome)
            item = (rep, route, _k(row), int(row.n), outcome)
            if verdict == "yes":
                agree.append(item)
            elif verdict == "no":
                disagree.append(item)
    return agree, disagree


def _toward_thesis(df: pd.DataFrame, setups: Sequence[HomingSetup], item: tuple) -> list[str]:
    """The one-change ablations that move a disagreeing model toward the thesis's outcome (turns route only)."""
    rep, route, _, _, outcome = item
    return moved_by(df, setups, rep, route, +1 if outcome == "home" else -1) if route == "turns" else []


def _old_setup(df: pd.DataFrame, setups: Sequence[HomingSetup]) -> tuple[list[str], list[str]]:
    """famcli 0.1's setup re-flown: its "rep k/n" cells, and the one-change ablations that alone move a
    representation's success on the turns route."""
    cells = [f"{_REP_NAMES[rep]} {_k(row)}/{int(row.n)}" for rep in REPRESENTATIONS
             if (row := _row(df, "famcli-0.1", "turns", rep, "perfect")) is not None]
    movers = sorted({m.split(" (")[0] for rep in REPRESENTATIONS for m in moved_by(df, setups, rep)})
    return cells, movers


def homing_summary(df: pd.DataFrame, setups: Sequence[HomingSetup]) -> list[str]:
    """The section's opening lines: the thesis's result, famcli's, and what moves one to the other."""
    rep_setup = next((s for s in setups if s.name == "replicated"), None)
    lines = ["**The thesis** (§VII, one noise-free flight per model, judged by eye from Figs. 18–20): on the turns "
             "route textons and HSV approximately reach home and raw pixels diverge; on the alternating route raw "
             "pixels do less well, HSV slightly better than textons, Infomax textons better than their perfect "
             "memory; on the half circle no method reaches home, all get about halfway."]
    for name, words in (("thesis", "as the thesis flew it (no noise, one flight)"),
                        ("replicated", f"replicated ({rep_setup.trials if rep_setup else '?'} trial{'s' * (not rep_setup or rep_setup.trials != 1)} per model, heading "
                                       f"noise {rep_setup.noise_text() if rep_setup else '?'})")):
        parts = []
        for route in (s for s in THESIS_HOMING if (df.route == s).any()):
            cells = []
            for rep in REPRESENTATIONS:
                row = _row(df, name, route, rep, "perfect")
                if row is None:
                    continue
                cells.append(f"{_REP_NAMES[rep]} {_k(row)}/{int(row.n)}" if name == "replicated" else
                             f"{_REP_NAMES[rep]} {'home' if _k(row) else 'not home'} "
                             f"(closest {row.min_distance_m:.2f} m)")
            if cells:
                parts.append(f"{route}: " + ", ".join(cells))
        if parts:
            lines.append(f"**famcli, {words}**, perfect memory, home = within {VERDICT_RADIUS_M:g} m: "
                         + "; ".join(parts) + ".")
    _, disagree = _against_thesis(df)
    items = []
    for item in disagree:
        rep, route, k, n, outcome = item
        toward = _toward_thesis(df, setups, item)
        cause = ("; one change that moves it toward the thesis: " + ", ".join(toward)) if toward else (
            "; no ablation flown moves it toward the thesis" if route == "turns" else
            "; the ablations fly the turns route only")
        items.append(f"{_REP_NAMES[rep]} on the {route} route ({k}/{n} home, the thesis: {outcome}){cause}")
    lines.append("**famcli disagrees with the thesis** on: " + "; ".join(items) + "." if items else
                 "**famcli agrees with the thesis** on every route and representation it names as home or not home "
                 "(replicated trials, Wilson intervals on the thesis's side of 50 % or holding it).")
    old = next((s for s in setups if s.name == "famcli-0.1"), None)
    cells, movers = _old_setup(df, setups)
    if old is not None and cells:
        lines.append(f"**famcli 0.1's report** ({old.change.split(': ', 1)[-1]}), re-flown here on the turns route: "
                     + ", ".join(cells) + "." + (f" Of its changes, {' and '.join(movers)} alone "
                                                 f"move{'s' if len(movers) == 1 else ''} success on that route: the "
                                                 "measured cause." if movers else ""))
    return lines


def homing_tables(df: pd.DataFrame, setups: Sequence[HomingSetup]) -> tuple[str, str]:
    """Per-route results (thesis beside famcli) and the ablation table, as markdown."""
    from famcli.report.tables import markdown_table

    rows = []
    for route in (r for r in THESIS_HOMING if (df.route == r).any()):
        for memory in ("perfect", "infomax"):
            for rep in REPRESENTATIONS:
                thesis_row, rep_row = _row(df, "thesis", route, rep, memory), _row(df, "replicated", route, rep, memory)
                if rep_row is None:
                    continue
                outcome, words = thesis_outcome(route, rep, memory)
                free = (f"{thesis_row.min_distance_m:.2f} m, {'home' if _k(thesis_row) else 'not home'}"
                        if thesis_row is not None else "—")
                rows.append((f"{route} (Fig. {THESIS_HOMING[route]['figure']})", _REP_NAMES[rep], memory, words, free,
                             *(_rate_cell(rep_row, r) for r in (0.5, 1.0, 2.0)),
                             f"{rep_row.min_distance_m:.2f}", f"{rep_row.route_flown_share:.0%}",
                             f"{rep_row.mean_route_distance_m:.2f}", f"{rep_row.rate_hz:g}",
                             rate_verdict(_k(rep_row), int(rep_row.n), outcome)))
    results = markdown_table(["route", "representation", "memory", "thesis", "noise-free flight: closest, ≤ 1 m",
                              "≤ 0.5 m (95 % CI)", "≤ 1 m (95 % CI)", "≤ 2 m (95 % CI)", "closest [m], median",
                              "route flown, median", "distance to route [m], median", "rate [Hz]", "agrees?"], rows)
    ab_rows = []
    for s in setups:
        if s.name in ("thesis", "replicated"):
            continue
        cells = []
        for rep in REPRESENTATIONS:
            row, base = _row(df, s.name, "turns", rep, "perfect"), _row(df, "replicated", "turns", rep, "perfect")
            cells.append(_delta_cell(row, base) if row is not None and base is not None else "—")
        ab_rows.append((s.label, s.change, *cells))
    base_cells = []
    for rep in REPRESENTATIONS:
        base = _row(df, "replicated", "turns", rep, "perfect")
        base_cells.append(f"{_k(base)}/{int(base.n)}" if base is not None else "—")
    ablations = markdown_table(["setup", "the one change", "raw pixels ≤ 1 m; Δ (95 % CI)", "textons ≤ 1 m; Δ",
                                "HSV ≤ 1 m; Δ"], [("replicated", "— (the reference)", *base_cells), *ab_rows])
    return results, ablations


def homing_headline(df: pd.DataFrame, setups: Sequence[HomingSetup]) -> str:
    """One paragraph for the report's first screen: where famcli and the thesis agree on homing, where not, why."""
    agree, disagree = _against_thesis(df)

    def words(items):
        return ", ".join(f"{_REP_NAMES[r]} on the {k} route {kk}/{n} home (thesis: {o})" for r, k, kk, n, o in items)

    n = next((s.trials for s in setups if s.name == "replicated"), 0)
    parts = [f"perfect memory, home = within {VERDICT_RADIUS_M:g} m, {n} replicated trial{'s' * (n != 1)} per model"]
    if agree:
        parts.append("as the thesis: " + words(agree))
    if disagree:
        causes = sorted({m.split(" (")[0] for item in disagree for m in _toward_thesis(df, setups, item)})
        parts.append("**not as the thesis**: " + words(disagree))
        parts.append("no single change flown moves these toward the thesis (the ablations fly the turns route)"
                     if not causes else "changes that move them toward the thesis: " + ", ".join(causes))
    cells, movers = _old_setup(df, setups)
    if cells:
        parts.append("famcli 0.1's setup re-flown on the turns route: " + ", ".join(cells) + (
            f"; of its changes, {' and '.join(movers)} alone move{'s' if len(movers) == 1 else ''} success on "
            "that route" if movers else ""))
    return "; ".join(parts) + "."
