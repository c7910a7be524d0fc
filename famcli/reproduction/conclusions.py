"""The thesis's qualitative conclusions (§§V–IX) as rows: claim, famcli's evidence, and a verdict.

A verdict is decided by an interval wherever numbers decide it:

- an ordering "A above B" over the places of one scene: the percentile-bootstrap interval (2,000 resamples,
  seed 0) of the mean per-place difference A − B; *reproduced* when it lies above 0, *not reproduced* when
  it lies below, *cannot tell* when it holds 0;
- "A similar to B": the same interval inside ± a stated margin (*reproduced*), wholly outside it (*not*);
- scene against scene (different places): the bootstrap interval of the difference of means, each scene
  resampled on its own;
- a homing outcome "X gets home": the Wilson interval of its success rate within
  :data:`~famcli.reproduction.homing_study.VERDICT_RADIUS_M` over the replicated trials, above or below 50 %;
  "X homes better than Y": Newcombe's interval of the difference of the two rates;
- a count from one map (local optima): the thesis's ordering holds under every definition counted
  (*reproduced*), under none (*not*), under some (*cannot tell*).

Where the run lacks what a claim needs (real imagery without ``--data``), the verdict is *cannot tell* and
the evidence says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

__all__ = ["Verdict", "Claim", "Evidence", "evaluate_claims", "tally", "claims_table", "paired_difference",
           "unpaired_difference", "order_verdict", "similar_verdict"]


class Verdict(str, Enum):
    REPRODUCED = "reproduced"
    NOT_REPRODUCED = "not reproduced"
    CANNOT_TELL = "cannot tell"


@dataclass(frozen=True)
class Claim:
    """One conclusion of the thesis, with what this run measured and the verdict it supports."""

    section: str
    claim: str
    evidence: str
    verdict: Verdict


@dataclass
class Evidence:
    """What a reproduction measured, by scene: per-place rotation metrics, translation maps, homing trials.

    ``rotation[scene]`` is ``{rep: {place: {"boa_pct", "peak_ratio", "correlation"}}}`` (a rotation
    summary.json's ``per_place``); ``translation[scene]`` a translation ``map.csv`` as a DataFrame;
    ``smoothing[scene]`` ``{rep: {span: BoA %}}`` under the MATLAB reading; ``homing`` the rows of
    :func:`famcli.reproduction.homing_study.load_study` and ``homing_trials`` its flights
    (:func:`famcli.reproduction.homing_study.load_trials`); scenes are ``hall``, ``room``, ``cyberzoo`` and,
    with real imagery, ``real``.
    """

    rotation: dict[str, dict] = field(default_factory=dict)
    translation: dict[str, pd.DataFrame] = field(default_factory=dict)
    smoothing: dict[str, dict] = field(default_factory=dict)
    homing: pd.DataFrame | None = None
    homing_trials: pd.DataFrame | None = None  # one row per flight: setup, route and trials.csv's columns


_REP = {"raw": "raw pixels", "textons": "textons", "hsv": "HSV"}
_METRIC = {"boa_pct": ("BoA", "%", 1), "peak_ratio": ("peak ratio", "", 2), "correlation": ("correlation", "", 3)}
_SCENE = {"hall": "sports hall", "room": "photo room", "cyberzoo": "photo room, Cyberzoo layout",
          "real": "12 real panoramas"}


def paired_difference(a: Mapping[str, float], b: Mapping[str, float], seed: int = 0) -> tuple[float, float, float]:
    """Mean of a[p] − b[p] over the places both have, with its 95 % percentile-bootstrap interval."""
    from famcli.report.comparison import bootstrap_ci

    places = [p for p in a if p in b]
    return bootstrap_ci([a[p] - b[p] for p in places], "mean", seed=seed)


def unpaired_difference(a: Sequence[float], b: Sequence[float], n_resamples: int = 2000,
                        seed: int = 0) -> tuple[float, float, float]:
    """mean(a) − mean(b) with a 95 % percentile-bootstrap interval, each sample resampled on its own."""
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    rng = np.random.default_rng(seed)
    dx = x[rng.integers(0, x.size, size=(n_resamples, x.size))].mean(axis=1)
    dy = y[rng.integers(0, y.size, size=(n_resamples, y.size))].mean(axis=1)
    lo, hi = np.quantile(dx - dy, [0.025, 0.975], method="inverted_cdf")
    return float(x.mean() - y.mean()), float(lo), float(hi)


def order_verdict(low: float, high: float) -> Verdict:
    """An interval of a difference the thesis says is positive."""
    if low > 0:
        return Verdict.REPRODUCED
    if high < 0:
        return Verdict.NOT_REPRODUCED
    return Verdict.CANNOT_TELL


def similar_verdict(low: float, high: float, margin: float) -> Verdict:
    """An interval of a difference the thesis says is small: inside ± margin, or wholly outside it."""
    if -margin < low and high < margin:
        return Verdict.REPRODUCED
    if low >= margin or high <= -margin:
        return Verdict.NOT_REPRODUCED
    return Verdict.CANNOT_TELL


def _fmt(v: float, d: int) -> str:
    return f"{v:+.{d}f}"


def _values(ev: Evidence, scene: str, rep: str, metric: str) -> dict[str, float]:
    return {p: float(v[metric]) for p, v in ev.rotation[scene][rep].items()}


def _above(ev: Evidence, section: str, claim: str, scene: str, metric: str,
           pairs: Sequence[tuple[str, str]]) -> Claim:
    """A claim that each (A, B) in ``pairs`` has A's metric above B's in one scene: every pair must hold."""
    if scene not in ev.rotation:
        return Claim(section, claim, f"no {_SCENE[scene]} rotation in this run", Verdict.CANNOT_TELL)
    name, unit, d = _METRIC[metric]
    parts, verdicts = [], []
    for a, b in pairs:
        m, lo, hi = paired_difference(_values(ev, scene, a, metric), _values(ev, scene, b, metric))
        parts.append(f"{_REP[a]} − {_REP[b]} {_fmt(m, d)}{unit} ({_fmt(lo, d)} to {_fmt(hi, d)})")
        verdicts.append(order_verdict(lo, hi))
    return Claim(section, claim, f"{_SCENE[scene]}, {name} per place: " + "; ".join(parts), _all(verdicts))


def _all(verdicts: Sequence[Verdict]) -> Verdict:
    """A claim of several parts: reproduced if all are, not reproduced if any is contradicted."""
    if all(v is Verdict.REPRODUCED for v in verdicts):
        return Verdict.REPRODUCED
    if any(v is Verdict.NOT_REPRODUCED for v in verdicts):
        return Verdict.NOT_REPRODUCED
    return Verdict.CANNOT_TELL


def _similar(ev: Evidence, section: str, claim: str, scene: str, metric: str, a: str, b: str,
             margin: float) -> Claim:
    if scene not in ev.rotation:
        return Claim(section, claim, f"no {_SCENE[scene]} rotation in this run", Verdict.CANNOT_TELL)
    name, unit, d = _METRIC[metric]
    m, lo, hi = paired_difference(_values(ev, scene, a, metric), _values(ev, scene, b, metric))
    return Claim(section, claim, f"{_SCENE[scene]}, {name}: {_REP[a]} − {_REP[b]} {_fmt(m, d)}{unit} ({_fmt(lo, d)} "
                 f"to {_fmt(hi, d)}); similar means inside ±{margin:g}{unit}", similar_verdict(lo, hi, margin))


def _scenes_differ(ev: Evidence, section: str, claim: str, higher: str, lower: str, metric: str,
                   reps: Sequence[str], missing: str = "") -> Claim:
    if higher not in ev.rotation or lower not in ev.rotation:
        return Claim(section, claim, missing or f"this run has no {_SCENE.get(higher, higher)} or "
                     f"{_SCENE.get(lower, lower)} rotation", Verdict.CANNOT_TELL)
    name, unit, d = _METRIC[metric]
    parts, verdicts = [], []
    for rep in reps:
        m, lo, hi = unpaired_difference(list(_values(ev, higher, rep, metric).values()),
                                        list(_values(ev, lower, rep, metric).values()))
        parts.append(f"{_REP[rep]} {_fmt(m, d)}{unit} ({_fmt(lo, d)} to {_fmt(hi, d)})")
        verdicts.append(order_verdict(lo, hi))
    return Claim(section, claim, f"{name}, {_SCENE[higher]} − {_SCENE[lower]}: " + "; ".join(parts), _all(verdicts))


def _smoothing(ev: Evidence, section: str, claim: str) -> Claim:
    from famcli.report import OVER_SMOOTHED_SPAN

    if not ev.smoothing:
        return Claim(section, claim, "no smoothing sweep in this run", Verdict.CANNOT_TELL)
    over = f"{OVER_SMOOTHED_SPAN:g}"
    parts, verdicts = [], []
    for scene, by_rep in ev.smoothing.items():
        for rep, by_span in by_rep.items():
            best = max(by_span, key=lambda k: (by_span[k], -float(k)))
            near = 20 <= float(best) <= 40
            worse = by_span[over] < by_span[best]
            parts.append(f"{_SCENE[scene]} {_REP[rep]}: best {best} ({by_span[best]:.1f} %), {over}: {by_span[over]:.1f} %")
            verdicts.append(Verdict.REPRODUCED if near and worse else Verdict.NOT_REPRODUCED)
    n_ok = sum(v is Verdict.REPRODUCED for v in verdicts)
    verdict = (Verdict.REPRODUCED if n_ok == len(verdicts) else Verdict.NOT_REPRODUCED if n_ok == 0
               else Verdict.CANNOT_TELL)
    return Claim(section, claim, f"MATLAB reading, span in samples, BoA of the mean over places ({n_ok} of "
                 f"{len(verdicts)} curves best at 20–40 and lower at {over}): " + "; ".join(parts), verdict)


def _map_grid(df: pd.DataFrame, rep: str) -> np.ndarray:
    g = df[df.representation == rep]
    xs, ys = np.unique(g.x.round(6)), np.unique(g.y.round(6))
    out = np.full((ys.size, xs.size), np.nan)
    out[np.searchsorted(ys, g.y.round(6)), np.searchsorted(xs, g.x.round(6))] = g.familiarity.to_numpy()
    return out


def optima_range(df: pd.DataFrame, rep: str) -> dict[str, int]:
    """Local optima of one representation's map under each of :data:`OPTIMA_DEFINITIONS`."""
    from famcli.analysis.translation import OPTIMA_DEFINITIONS, count_local_optima

    grid = _map_grid(df, rep)
    return {name: count_local_optima(grid, boundary=b, plateau_tolerance=t) for name, (b, t) in
            OPTIMA_DEFINITIONS.items()}


def _region(ev: Evidence, section: str, claim: str) -> Claim:
    from famcli.analysis.translation import familiar_region_fraction

    if not ev.translation:
        return Claim(section, claim, "no translation maps in this run", Verdict.CANNOT_TELL)
    parts, verdicts = [], []
    for scene, df in ev.translation.items():
        share = {r: familiar_region_fraction(_map_grid(df, r)) for r in ("raw", "textons", "hsv")}
        parts.append(f"{_SCENE[scene]}: " + ", ".join(f"{_REP[r]} {share[r]:.0%}" for r in share))
        ok = share["raw"] < share["textons"] and share["raw"] < share["hsv"]
        verdicts.append(Verdict.REPRODUCED if ok else Verdict.NOT_REPRODUCED)
    return Claim(section, claim, "share of the map's places within 10 % of its range from the best (one map per "
                 "scene, no interval): " + "; ".join(parts), _all(verdicts) if len(set(verdicts)) == 1
                 else Verdict.CANNOT_TELL)


def _optima_order(ev: Evidence, section: str, claim: str, scene: str, more: Sequence[str], than: str) -> Claim:
    if scene not in ev.translation:
        return Claim(section, claim, f"no {_SCENE[scene]} translation map in this run", Verdict.CANNOT_TELL)
    counts = {r: optima_range(ev.translation[scene], r) for r in ("raw", "textons", "hsv")}
    holds = [all(counts[m][d] > counts[than][d] for m in more) for d in counts[than]]
    text = "; ".join(f"{_REP[r]} {min(c.values())}–{max(c.values())}" for r, c in counts.items())
    verdict = (Verdict.REPRODUCED if all(holds) else Verdict.NOT_REPRODUCED if not any(holds)
               else Verdict.CANNOT_TELL)
    return Claim(section, claim, f"{_SCENE[scene]}, local optima over the four definitions (strict or 1 % plateau, "
                 f"edges in or out): {text}; the ordering holds under {sum(holds)} of {len(holds)}", verdict)


# -- homing ---------------------------------------------------------------------------------------------


def _homing_rows(ev: Evidence, setup: str, route: str, models: Sequence[tuple[str, str]] = ()) -> pd.DataFrame | None:
    """The study's rows of one setup and route; None unless it has every one of ``models`` (rep, memory)."""
    if ev.homing is None or ev.homing.empty:
        return None
    rows = ev.homing[(ev.homing.setup == setup) & (ev.homing.route == route)]
    have = set(zip(rows.representation, rows.memory))
    return rows if len(rows) and all(m in have for m in models) else None


def _k_n(rows: pd.DataFrame, rep: str, memory: str = "perfect") -> tuple[int, int, pd.Series]:
    from famcli.reproduction.homing_study import VERDICT_RADIUS_M

    r = rows[(rows.representation == rep) & (rows.memory == memory)].iloc[0]
    return int(r[f"k_{VERDICT_RADIUS_M:g}m"]), int(r.n), r


def _homes(ev: Evidence, section: str, claim: str, route: str, rep: str, home: bool) -> Claim:
    from famcli.homing.trial import wilson_interval
    from famcli.reproduction.homing_study import VERDICT_RADIUS_M

    rows = _homing_rows(ev, "replicated", route, [(rep, "perfect")])
    if rows is None:
        return Claim(section, claim, f"no replicated {route} homing in this run", Verdict.CANNOT_TELL)
    k, n, _ = _k_n(rows, rep)
    lo, hi = wilson_interval(k, n)
    evidence = (f"{_REP[rep]}, perfect memory: {k}/{n} trials within {VERDICT_RADIUS_M:g} m of home "
                f"(Wilson {lo:.0%}–{hi:.0%})" + _noise_free(ev, route, rep))
    if lo > 0.5:
        v = Verdict.REPRODUCED if home else Verdict.NOT_REPRODUCED
    elif hi < 0.5:
        v = Verdict.NOT_REPRODUCED if home else Verdict.REPRODUCED
    else:
        v = Verdict.CANNOT_TELL
    return Claim(section, claim, evidence, v)


def _noise_free(ev: Evidence, route: str, rep: str, memory: str = "perfect") -> str:
    rows = _homing_rows(ev, "thesis", route)
    if rows is None:
        return ""
    r = rows[(rows.representation == rep) & (rows.memory == memory)]
    if not len(r):
        return ""
    return f"; the noise-free flight came within {float(r.iloc[0].min_distance_m):.2f} m"


def _better(ev: Evidence, section: str, claim: str, route: str, a: tuple[str, str], b: tuple[str, str],
            setup_a: str = "replicated", setup_b: str = "replicated") -> Claim:
    from famcli.reproduction.homing_study import VERDICT_RADIUS_M, newcombe_interval

    ra, rb = _homing_rows(ev, setup_a, route, [a]), _homing_rows(ev, setup_b, route, [b])
    if ra is None or rb is None:
        which = " and ".join(dict.fromkeys(f"{s} {x[0]}/{x[1]}" for s, x in ((setup_a, a), (setup_b, b))))
        return Claim(section, claim, f"no {which} homing on the {route} route in this run", Verdict.CANNOT_TELL)
    ka, na, _ = _k_n(ra, *a)
    kb, nb, _ = _k_n(rb, *b)
    lo, hi = newcombe_interval(ka, na, kb, nb)

    def name(x, setup):
        extra = "" if setup == "replicated" else f" ({setup})"
        return f"{_REP[x[0]]}/{x[1]}{extra}"

    return Claim(section, claim, f"within {VERDICT_RADIUS_M:g} m: {name(a, setup_a)} {ka}/{na}, {name(b, setup_b)} "
                 f"{kb}/{nb}; difference {ka / na - kb / nb:+.0%} (Newcombe {lo:+.0%} to {hi:+.0%})",
                 order_verdict(lo, hi))


def _halfway(ev: Evidence, section: str, claim: str) -> Claim:
    rows = _homing_rows(ev, "replicated", "half-circle")
    if rows is None:
        return Claim(section, claim, "no replicated half-circle homing in this run", Verdict.CANNOT_TELL)
    shares = {(r.representation, r.memory): float(r.route_flown_share) for r in rows.itertuples()}
    ok = [1 / 3 <= s <= 2 / 3 for s in shares.values()]
    v = Verdict.REPRODUCED if all(ok) else Verdict.NOT_REPRODUCED if not any(ok) else Verdict.CANNOT_TELL
    return Claim(section, claim, "median share of the route flown (within 2 m of it): " + ", ".join(
        f"{_REP[r]}/{m} {s:.0%}" for (r, m), s in shares.items()) + f"; halfway read as a third to two thirds "
        f"({sum(ok)} of {len(ok)})", v)


def _none_home(ev: Evidence, section: str, claim: str) -> Claim:
    from famcli.homing.trial import wilson_interval
    from famcli.reproduction.homing_study import VERDICT_RADIUS_M

    rows = _homing_rows(ev, "replicated", "half-circle")
    if rows is None:
        return Claim(section, claim, "no replicated half-circle homing in this run", Verdict.CANNOT_TELL)
    parts, verdicts = [], []
    for _, r in rows.iterrows():
        k, n = int(r[f"k_{VERDICT_RADIUS_M:g}m"]), int(r["n"])
        lo, hi = wilson_interval(k, n)
        parts.append(f"{_REP[r['representation']]}/{r['memory']} {k}/{n}")
        verdicts.append(Verdict.REPRODUCED if hi < 0.5 else Verdict.NOT_REPRODUCED if lo > 0.5 else Verdict.CANNOT_TELL)
    return Claim(section, claim, f"within {VERDICT_RADIUS_M:g} m: " + ", ".join(parts), _all(verdicts))


def _trial_values(ev: Evidence, route: str, rep: str, column: str, setup: str = "replicated",
                  memory: str = "perfect") -> np.ndarray | None:
    t = ev.homing_trials
    if t is None or t.empty:
        return None
    g = t[(t.setup == setup) & (t.route == route) & (t.representation == rep) & (t.memory == memory)]
    return g[column].to_numpy(dtype=float) if len(g) else None


def _tracking(ev: Evidence, section: str, claim: str) -> Claim:
    parts, verdicts = [], []
    for route in ("turns", "alternating"):
        tex = _trial_values(ev, route, "textons", "mean_route_distance_m")
        others = {r: _trial_values(ev, route, r, "mean_route_distance_m") for r in ("raw", "hsv")}
        if tex is None or any(v is None for v in others.values()):
            return Claim(section, claim, f"no replicated {route} flights in this run", Verdict.CANNOT_TELL)
        for rep, v in others.items():
            m, lo, hi = unpaired_difference(v, tex)
            parts.append(f"{route}: {_REP[rep]} − textons {m:+.2f} m ({lo:+.2f} to {hi:+.2f})")
            verdicts.append(order_verdict(lo, hi))
    return Claim(section, claim, "mean distance to the route per flight (perfect memory, bootstrap over flights): "
                 + "; ".join(parts), _all(verdicts))


def _final_error(ev: Evidence, section: str, claim: str) -> Claim:
    parts, verdicts = [], []
    for route in ("turns", "alternating"):
        h, t = (_trial_values(ev, route, r, "final_distance_m") for r in ("hsv", "textons"))
        if h is None or t is None:
            return Claim(section, claim, f"no replicated {route} flights in this run", Verdict.CANNOT_TELL)
        m, lo, hi = unpaired_difference(t, h)
        parts.append(f"{route}: textons − HSV {m:+.2f} m ({lo:+.2f} to {hi:+.2f})")
        verdicts.append(order_verdict(lo, hi))
    # "sometimes": on at least one route HSV ends nearer; contradicted only if textons end nearer on every route
    v = (Verdict.REPRODUCED if Verdict.REPRODUCED in verdicts else
         Verdict.NOT_REPRODUCED if all(x is Verdict.NOT_REPRODUCED for x in verdicts) else Verdict.CANNOT_TELL)
    return Claim(section, claim, "final distance to home per flight (perfect memory, bootstrap over flights; a "
                 "flight stops within 0.5 m, so this compares where they stopped): " + "; ".join(parts), v)


#: The claims, in the thesis's order: (section, claim, how this run decides it).
def _claims() -> list[tuple[str, str, Callable[[Evidence], Claim]]]:
    c: list[tuple[str, str, Callable[[Evidence], Claim]]] = []

    def add(section: str, claim: str, fn: Callable[..., Claim], *args) -> None:
        c.append((section, claim, lambda ev, s=section, t=claim, a=args: fn(ev, s, t, *a)))

    add("§V-A, Table I", "Sports hall: raw pixels and textons have a similar BoA (37.3 %, 36.7 %)", _similar,
        "hall", "boa_pct", "raw", "textons", 5.0)
    add("§V-A, Table I", "Sports hall: HSV's BoA far below raw pixels' and textons' (6.9 %)", _above, "hall",
        "boa_pct", (("raw", "hsv"), ("textons", "hsv")))
    add("§V-A, Table I", "Sports hall: HSV's correlation lowest (0.80 against 0.98)", _above, "hall",
        "correlation", (("raw", "hsv"), ("textons", "hsv")))
    add("§V-A, Table I", "Sports hall: raw pixels have the highest peak ratio (0.57)", _above, "hall",
        "peak_ratio", (("raw", "textons"), ("raw", "hsv")))
    add("§V-A, Table I", "Photo room: raw pixels and textons have a similar BoA (21.6 %, 22.0 %)", _similar,
        "room", "boa_pct", "raw", "textons", 5.0)
    add("§V-A, Table I", "Photo room: HSV's BoA lowest (9.02 %)", _above, "room", "boa_pct",
        (("raw", "hsv"), ("textons", "hsv")))
    add("§V-A, Table I", "Photo room: raw pixels have the highest peak ratio, HSV the lowest", _above, "room",
        "peak_ratio", (("raw", "textons"), ("textons", "hsv")))
    add("§V-A", "BoAs lower in the photo room than in the hall for raw pixels and textons", _scenes_differ,
        "hall", "room", "boa_pct", ("raw", "textons"))
    add("§V-A", "HSV the other way: BoA higher in the photo room than in the hall", _scenes_differ, "room", "hall",
        "boa_pct", ("hsv",))
    add("§V-A", "HSV's correlation lower in the hall (its colours make the histograms noisy)", _scenes_differ,
        "room", "hall", "correlation", ("hsv",))
    add("§V-A, Figs. 10, 12", "Smoothing raises the BoA to a best span near 30 and lowers it by 70", _smoothing)
    add("§V-B, Figs. 13, 14", "Raw pixels have the most distinct translation peak; textons and HSV a larger "
        "familiar region", _region)
    add("§V-B, Table II", "Sports hall: textons and HSV have more local optima than raw pixels (5, 4 against 2)",
        _optima_order, "hall", ("textons", "hsv"), "raw")
    add("§V-B, Table II", "Photo room: raw pixels have the most local optima (3 against 1, 2)", _optima_order,
        "room", ("raw",), "textons")
    add("§VI, Table III", "Cyberzoo: textons' and HSV's BoA above raw pixels' (12.7 %, 11.7 % against 9.13 %)",
        _above, "cyberzoo", "boa_pct", (("textons", "raw"), ("hsv", "raw")))
    add("§VI, Table III", "Cyberzoo: raw pixels have the highest peak ratio (0.52)", _above, "cyberzoo",
        "peak_ratio", (("raw", "textons"), ("raw", "hsv")))
    add("§VI", "Real imagery gives smaller BoAs than the simulated hall (raw pixels, textons)", _scenes_differ,
        "hall", "real", "boa_pct", ("raw", "textons"),
        "needs real imagery: `make reproduce DATA=…` adds the 12 real panoramas")
    add("§VI", "HSV does better on real imagery than in the simulated hall (BoA)", _scenes_differ, "real", "hall",
        "boa_pct", ("hsv",), "needs real imagery: `make reproduce DATA=…` adds the 12 real panoramas")
    add("§VII, Fig. 18", "Turns route: textons approximately reach home", _homes, "turns", "textons", True)
    add("§VII, Fig. 18", "Turns route: HSV approximately reaches home", _homes, "turns", "hsv", True)
    add("§VII, Fig. 18", "Turns route: raw pixels diverge from the route (do not get home)", _homes, "turns", "raw",
        False)
    add("§VII, Fig. 18", "Turns route: textons and HSV home better than raw pixels", _better_two, "turns",
        ("textons", "hsv"), "raw")
    add("§VII, Fig. 18", "Textons turn a little late (their loop runs at ≈1 Hz)", _not_measured,
        "famcli measures no turn timing (a lag between the route's turns and the flight's); the paths are in the "
        "figures below")
    add("§VII, Fig. 18", "HSV turns early and cuts the path", _not_measured,
        "famcli measures no corner-cutting; its path length is no proxy, since a flight's length depends on where "
        "it crosses the stop radius")
    add("§VII, Fig. 18", "Infomax slightly worse than the perfect memory, quite similar", _slightly_worse, "turns")
    add("§VII, Fig. 19", "Alternating route: raw pixels home less well than textons and HSV", _better_two,
        "alternating", ("textons", "hsv"), "raw")
    add("§VII, Fig. 19", "Alternating route: HSV slightly better than textons", _better, "alternating",
        ("hsv", "perfect"), ("textons", "perfect"))
    add("§VII, Fig. 19", "Alternating route: Infomax textons better than perfect-memory textons", _better,
        "alternating", ("textons", "infomax"), ("textons", "perfect"))
    add("§VII, Fig. 20", "Half circle: no method reaches home", _none_home)
    add("§VII, Fig. 20", "Half circle: all get about halfway", _halfway)
    add("§VIII", "Textons track the route best", _tracking)
    add("§VIII", "HSV's final error from home sometimes smaller than textons'", _final_error)
    add("§VIII", "HSV homes well because it runs fast (20 Hz): at 5 Hz it homes less often", _rate_effect, "hsv",
        "replicated", "rate-5hz")
    add("§IX", "Faster texton matching would home better: textons at 5 Hz above textons at 1 Hz", _rate_effect,
        "textons", "rate-5hz", "replicated")
    return c


def _slightly_worse(ev: Evidence, section: str, claim: str, route: str, margin: float = 0.25) -> Claim:
    """Per representation: the perfect memory homes at least as well (Newcombe interval of perfect − Infomax
    above 0) and the gap is small (the interval inside ± ``margin``); every representation must hold both."""
    from famcli.reproduction.homing_study import newcombe_interval

    parts, verdicts = [], []
    for rep in ("raw", "textons", "hsv"):
        rp = _homing_rows(ev, "replicated", route, [(rep, "perfect"), (rep, "infomax")])
        if rp is None:
            return Claim(section, claim, f"no replicated {route} homing of both memories in this run",
                         Verdict.CANNOT_TELL)
        kp, n_p, _ = _k_n(rp, rep, "perfect")
        ki, n_i, _ = _k_n(rp, rep, "infomax")
        lo, hi = newcombe_interval(kp, n_p, ki, n_i)
        parts.append(f"{_REP[rep]} perfect {kp}/{n_p}, Infomax {ki}/{n_i} (perfect − Infomax {kp / n_p - ki / n_i:+.0%}, "
                     f"{lo:+.0%} to {hi:+.0%})")
        # "worse" alone cannot be contradicted by Infomax homing as well; "slightly" is contradicted by a large gap
        verdicts.append(_all([order_verdict(lo, hi) if lo > 0 or hi < 0 else Verdict.CANNOT_TELL,
                              similar_verdict(lo, hi, margin)]))
    return Claim(section, claim, f"{route} route, within 1 m: " + "; ".join(parts) + f"; slightly means inside "
                 f"±{margin:.0%}", _all(verdicts))


def _not_measured(ev: Evidence, section: str, claim: str, why: str) -> Claim:
    return Claim(section, claim, why, Verdict.CANNOT_TELL)


def _better_two(ev: Evidence, section: str, claim: str, route: str, better: Sequence[str], than: str) -> Claim:
    parts = [_better(ev, section, claim, route, (b, "perfect"), (than, "perfect")) for b in better]
    return Claim(section, claim, "; ".join(p.evidence for p in parts), _all([p.verdict for p in parts]))


def _rate_effect(ev: Evidence, section: str, claim: str, rep: str, faster: str, slower: str) -> Claim:
    c = _better(ev, section, claim, "turns", (rep, "perfect"), (rep, "perfect"), setup_a=faster, setup_b=slower)
    return Claim(section, claim, "turns route, " + c.evidence, c.verdict)


def evaluate_claims(evidence: Evidence) -> list[Claim]:
    """Every claim of :func:`_claims`, decided on ``evidence``."""
    return [fn(evidence) for _, _, fn in _claims()]


def tally(claims: Sequence[Claim]) -> dict[Verdict, int]:
    """How many claims have each verdict."""
    return {v: sum(c.verdict is v for c in claims) for v in Verdict}


def claims_table(claims: Sequence[Claim]) -> str:
    """The claims as a markdown table: claim (section) | famcli's evidence | verdict."""
    from famcli.report.tables import markdown_table

    return markdown_table(["claim (section)", "famcli's evidence (95 % CI)", "verdict"],
                          [(f"{c.claim} ({c.section})", c.evidence, c.verdict.value) for c in claims])


def load_evidence(out: Path, smoothing: Mapping[str, dict] | None = None, homing: pd.DataFrame | None = None,
                  homing_trials: pd.DataFrame | None = None) -> Evidence:
    """The evidence a results folder holds (the layout :mod:`famcli.reproduce` writes)."""
    import json

    out = Path(out)
    ev = Evidence(smoothing=dict(smoothing or {}), homing=homing, homing_trials=homing_trials)
    for scene, folder in (("hall", out / "sports-hall" / "rotation"), ("room", out / "photo-room-48x32" / "rotation"),
                          ("cyberzoo", out / "rotation"), ("real", out / "polyhaven-rotation")):
        if (folder / "summary.json").is_file():
            ev.rotation[scene] = json.loads((folder / "summary.json").read_text())["per_place"]
    for scene, folder in (("hall", out / "sports-hall" / "translation"),
                          ("room", out / "photo-room-48x32" / "translation")):
        if (folder / "map.csv").is_file():
            ev.translation[scene] = pd.read_csv(folder / "map.csv")
    return ev
