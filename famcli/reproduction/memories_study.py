"""Beyond the thesis: the mushroom body beside perfect memory and Infomax (REPORT.md's own section).

The thesis compares two memories. famcli adds a third, the mushroom body of Ardin et al. 2016
(famcli/memory/mushroom_body.py), and runs all of them on the thesis's Cyberzoo setup: the rotation
analysis at every place of the arena and the translation analysis of the translation grid, on one
input (raw pixels at the mushroom body's 36 × 10, so the memories, not the inputs, differ). The thesis's
own tables are left as they are. Rotation metrics carry 95 % percentile-bootstrap intervals over the
places (famcli.report.comparison.bootstrap_ci); the translation analysis has one map, so its local
optima are a count.

Homing: the mushroom body flies the sports-hall study's replicated setup (famcli.reproduction.homing_study: same
routes, trials, seeds and heading noise) on raw pixels, the paper's projection neurons, at the perfect memory's
16×32 third, so that its flights pair with the perfect memory's. It flies the paper's threshold coding only:
a top-k step costs several times as much (docs/memories.md). Success is within
:data:`~famcli.reproduction.homing_study.VERDICT_RADIUS_M` of home with a Wilson interval; the differences from
the perfect memory carry Newcombe's interval.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

__all__ = ["MEMORY_SETUPS", "RAW_SIZE", "HOMING_SETUP_NAME", "run_memories", "fly_memories_homing", "homing_rows",
           "memories_section"]

#: label → (the memory, its extra options): the thesis's two memories and the mushroom body's two codings.
MEMORY_SETUPS = {
    "perfect memory": ("perfect", ()),
    "Infomax (M = 200, 500 epochs)": ("infomax", ()),
    "mushroom body, threshold (the paper's)": ("mb", ("--mb-coding", "threshold")),
    "mushroom body, top-k": ("mb", ("--mb-coding", "top-k")),
}
#: One input for every memory: the mushroom body's 360 projection neurons (Ardin et al. 2016).
RAW_SIZE = "36x10"


#: The folder (setup name) of the mushroom body's homing flights.
HOMING_SETUP_NAME = "mb-threshold"


def _key(label: str) -> str:
    memory, extra = MEMORY_SETUPS[label]
    return "-".join([memory, *extra[1::2]])


def run_memories(famcli: Callable[..., None], out: Path, arena: Path, translation: Path, jobs: int = 2) -> Path:
    """Run the rotation and translation analyses with every memory of :data:`MEMORY_SETUPS`; their folder."""
    folder = out / "memories"
    folder.mkdir(exist_ok=True)
    for label, (memory, extra) in MEMORY_SETUPS.items():
        common = ("--representations", "raw", "--raw-size", RAW_SIZE, "--memory", memory, *extra)
        famcli("analyze", "rotation", arena, "-o", folder / f"rotation-{_key(label)}", *common, "--jobs", jobs)
        famcli("analyze", "translation", translation, "-o", folder / f"translation-{_key(label)}", *common)
    return folder


def fly_memories_homing(out: Path, plan, jobs: int = 2, progress: Callable[[str], None] | None = None) -> Path:
    """Fly the mushroom body on the homing study's replicated setup (``plan``: a
    :class:`~famcli.reproduction.homing_study.StudyPlan`); the folder holding ``<setup>/<route>/trials.csv``."""
    from dataclasses import replace

    from famcli.reproduction.homing_study import fly, study_setups

    replicated = next(s for s in study_setups(plan) if s.name == "replicated")
    setup = replace(replicated, name=HOMING_SETUP_NAME, label=f"mushroom body (threshold), {replicated.label}",
                    memories=("mb",), representations=("raw",), memory_params=(("coding", "threshold"),))
    folder = out / "memories" / "homing"
    for route in setup.routes:
        if progress:
            progress(f"memories: the mushroom body homing, {route} route ({setup.trials} trial(s))")
        fly(setup, route, folder / setup.name / route, {}, jobs=jobs, route_length_m=plan.route_length_m)
    return folder


def homing_rows(folder: Path, study_trials: pd.DataFrame) -> list[dict]:
    """Per route and memory, raw pixels: trials home within the verdict radius (k of n, Wilson interval), the
    median closest approach, and for the mushroom body the difference from the perfect memory (Newcombe)."""
    from famcli.homing.trial import reached_within, wilson_interval
    from famcli.reproduction.homing_study import THESIS_HOMING, VERDICT_RADIUS_M, load_trials, newcombe_interval

    flights = pd.concat([study_trials[(study_trials.setup == "replicated") & (study_trials.representation == "raw")],
                         load_trials(folder)], ignore_index=True)
    rows = []
    routes = list(dict.fromkeys(flights.route))
    for route in sorted(routes, key=lambda r: list(THESIS_HOMING).index(r) if r in THESIS_HOMING else len(routes)):
        by_memory = {}
        for memory in ("perfect", "infomax", "mb"):
            g = flights[(flights.route == route) & (flights.memory == memory)]
            if not len(g):
                continue
            k = int(np.nansum(reached_within(g.min_distance_m, VERDICT_RADIUS_M, float(g.stop_radius_m.iloc[0]))))
            by_memory[memory] = row = {"route": route, "memory": memory, "k": k, "n": int(len(g)),
                                       "interval": wilson_interval(k, len(g)),
                                       "min_distance_m": float(g.min_distance_m.median()),
                                       "flown_share": float(g.route_flown_share.median())}
            if memory == "mb" and "perfect" in by_memory:
                p = by_memory["perfect"]
                row["minus_perfect"] = (k / len(g) - p["k"] / p["n"], newcombe_interval(k, len(g), p["k"], p["n"]))
            rows.append(row)
    return rows


_HOMING_LABELS = {"perfect": "perfect memory (raw 16×32)", "infomax": "Infomax (raw 16×12)",
                  "mb": "mushroom body, threshold (raw 16×32)"}


def _homing_lines(folder: Path, study_trials: pd.DataFrame) -> list[str]:
    from famcli.report.tables import markdown_table
    from famcli.reproduction.homing_study import VERDICT_RADIUS_M

    rows = homing_rows(folder, study_trials)
    table = markdown_table(
        ["route", "memory", f"home within {VERDICT_RADIUS_M:g} m", "95 % interval", "median closest approach [m]",
         "median share of the route flown"],
        [(r["route"], _HOMING_LABELS[r["memory"]], f"{r['k']}/{r['n']}",
          f"{100 * r['interval'][0]:.0f}–{100 * r['interval'][1]:.0f} %", f"{r['min_distance_m']:.2f}",
          f"{r['flown_share']:.2f}") for r in rows])
    words = []
    for r in rows:
        if "minus_perfect" in r:
            d, (low, high) = r["minus_perfect"]
            verdict = ("home more often than the perfect memory" if low > 0 else
                       "home less often than the perfect memory" if high < 0 else
                       "the interval includes 0: these trials do not tell the two apart")
            words.append(f"on the {r['route']} route {r['k']}/{r['n']} home, {100 * d:+.0f} points "
                         f"[{100 * low:+.0f}, {100 * high:+.0f}] from the perfect memory ({verdict})")
    n = rows[0]["n"] if rows else 0
    return [
        "Homing: the mushroom body flies the sports hall's replicated setup below (the same routes, "
        f"{n} trial{'s' * (n != 1)} per route with the same seeds and heading noise, the window rule), on raw "
        "pixels at the perfect memory's 16×32 third, with the paper's threshold coding; perfect memory and Infomax "
        "are the replicated raw-pixel flights of that study. Intervals are Wilson's; the difference from the "
        "perfect memory carries Newcombe's interval.", "",
        table, "",
        ("The mushroom body: " + "; ".join(words) + ".") if words else "", "",
    ]


def _interval(values, digits: int) -> str:
    from famcli.report.comparison import bootstrap_ci

    value, low, high = bootstrap_ci(values)
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def memories_rows(folder: Path) -> list[dict]:
    """One row per memory: the rotation metrics' means over places (with their intervals) and the
    translation map's local optima."""
    rows = []
    for label in MEMORY_SETUPS:
        places = pd.read_csv(folder / f"rotation-{_key(label)}" / "places.csv", keep_default_na=False)
        summary = json.loads((folder / f"translation-{_key(label)}" / "summary.json").read_text())
        rows.append({"label": label, "places": len(places), "boa": places["boa_pct"].astype(float),
                     "peak_ratio": places["peak_ratio"].astype(float),
                     "correlation": places["correlation"].astype(float),
                     "local_optima": summary["local_optima"]["raw"],
                     "maximum_at_reference": summary["global_maximum_place"]["raw"] == summary["reference"]})
    return rows


def memories_section(folder: Path, homing: Path | None = None, study_trials: pd.DataFrame | None = None) -> list[str]:
    """REPORT.md's section: the tables (rotation and translation; homing when ``homing`` holds the mushroom body's
    flights and ``study_trials`` the homing study's), and what the mushroom body changes, in words made from its
    numbers."""
    from famcli.report.tables import markdown_table

    rows = memories_rows(folder)
    table = markdown_table(
        ["memory", "places", "BoA average [%]", "peak ratio average", "correlation average",
         "translation: local optima", "translation: maximum at the trained place"],
        [(r["label"], r["places"], _interval(r["boa"], 1), _interval(r["peak_ratio"], 3),
          _interval(r["correlation"], 3), r["local_optima"], "yes" if r["maximum_at_reference"] else "no")
         for r in rows])
    from famcli.report.comparison import bootstrap_ci

    by = {r["label"]: r for r in rows}
    perfect, p_low, p_high = bootstrap_ci(by["perfect memory"]["boa"])
    words = []
    for label in ("mushroom body, threshold (the paper's)", "mushroom body, top-k"):
        boa, low, high = bootstrap_ci(by[label]["boa"])
        relation = "larger than" if boa > perfect else "smaller than" if boa < perfect else "equal to"
        apart = "the intervals do not overlap" if high < p_low or low > p_high else \
            "the intervals overlap, so these places do not tell them apart"
        words.append(f"{label}: BoA average {boa:.1f} %, {relation} the perfect memory's {perfect:.1f} % ({apart})")
    return [
        "## Beyond the thesis: the mushroom body beside perfect memory and Infomax", "",
        "The thesis compares two memories; famcli adds the mushroom body of Ardin et al. 2016 (`--memory mb`: "
        "20,000 Kenyon cells of 10 random inputs, 1 % active, the output weights of a trained view's cells set to "
        "0; docs/memories.md). Here all of them run on the Cyberzoo setup above — the rotation analysis at every "
        f"place and the translation grid — on one input, raw pixels at {RAW_SIZE.replace('x', '×')} (the mushroom "
        "body's 360 inputs), so that only the memories differ. Intervals are 95 % percentile bootstraps over the "
        "places; the translation analysis has one map per memory.", "",
        table, "",
        "What it changes: " + "; ".join(words) + ". Under the threshold coding (the paper's), a view that reaches "
        "the one threshold less often than the trained view activates fewer Kenyon cells and scores as quiet: "
        "docs/memories.md says why famcli keeps it and offers top-k.", "",
        *(_homing_lines(homing, study_trials) if homing is not None and study_trials is not None else
          ["Homing with the mushroom body was not flown in this run.", ""]),
    ]
