"""``make reproduce``: the thesis's validation end to end, offline, on the embedded photo room.

Steps (each an ordinary famcli command, so the data takes the same path a user's does):

1. render the photo room as a Cyberzoo-style recording (rotation videos on a grid, a translation
   grid, routes as ROS 2 bags): ``famcli datasets render photo-room --layout cyberzoo``;
2. extract the rotation videos (``famcli extract video --rotation --placements``) and the route
   bags (``famcli extract bag``);
3. train textons (``famcli train-textons``);
4. ``famcli analyze rotation`` and ``famcli analyze translation`` (thesis Table III, Figs. 16–17), and
   the same for the simulated sports hall and photo room (Tables I and II), each with its ablations;
5. the sports-hall homing study (:mod:`famcli.reproduction.homing_study`: Figs. 18–20 flown as the
   thesis flew them, replicated with noise, ablated one change at a time), and ``famcli simulate
   homing`` in the photo room and along the recorded (rendered-then-extracted) arena;
6. the control-loop step rate of each model on this machine, beside the thesis's ~1 / 5 / 20 Hz;
7. write ``results/REPORT.md`` and ``REPORT.html`` (figures inline): the tallies and the thesis's
   conclusions first (:mod:`famcli.reproduction.conclusions`), setup notes from each step's run.json
   (:mod:`famcli.reproduction.notes`); and check them: every table has its rows, every claim its
   verdict, every figure is a non-blank PNG. The renders' frames, videos and bags are removed at the
   end unless ``--keep-work``.

``--data DIR`` (a folder holding the catalogue's panoramas, e.g. famcli's dataset cache after
``famcli datasets fetch polyhaven-hdri`` or ``make fetch-data``) adds the 12-place real-imagery rotation table and an indoor
panorama-room arena. ``--quick`` is the reduced form CI runs.
"""

from __future__ import annotations

import base64
import json
import logging
import re
import shutil
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import click
import numpy as np

from famcli.analysis.rotation import THESIS_TABLE_III
from famcli.errors import FamcliError, InputError, ParameterError
from famcli.progress import info
from famcli.report.tables import markdown_table

__all__ = ["main", "run", "verify_results", "THESIS_TABLES", "THESIS_HOMING"]

from famcli.reproduction.homing_study import THESIS_HOMING  # noqa: E402  (re-exported: the thesis's §VII outcomes)

# Table III's rows as the thesis prints them, from the one copy of its numbers.
_TABLE_III_ROWS = (("BoA average", "boa_mean_pct", "%"), ("BoA std. dev.", "boa_std_pct", "%"),
                   ("Peak ratio average", "peak_ratio_mean", ""), ("Peak ratio std. dev.", "peak_ratio_std", ""),
                   ("Correlation average", "correlation_mean", ""), ("Correlation std. dev.", "correlation_std", ""),
                   ("Local optima (translation)", "local_optima", ""))

THESIS_TABLES = {
    "I-sports-hall": {
        "title": "Thesis Table I — rotation, simulated sports hall (48×32)",
        "rows": [("BoA average", "37.3%", "36.7%", "6.90%"), ("BoA std. dev.", "16.5%", "12.0%", "3.77%"),
                 ("Peak ratio average", "0.57", "0.43", "0.53"), ("Peak ratio std. dev.", "0.10", "0.076", "0.13"),
                 ("Correlation average", "0.98", "0.98", "0.80"), ("Correlation std. dev.", "0.051", "0.0091", "0.14")],
    },
    "I-photo-room": {
        "title": "Thesis Table I — rotation, simulated photo room (48×32)",
        "rows": [("BoA average", "21.6%", "22.0%", "9.02%"), ("BoA std. dev.", "7.51%", "8.89%", "4.21%"),
                 ("Peak ratio average", "0.58", "0.49", "0.37"), ("Peak ratio std. dev.", "0.092", "0.12", "0.089"),
                 ("Correlation average", "0.96", "0.94", "0.90"), ("Correlation std. dev.", "0.023", "0.026", "0.037")],
    },
    "II": {
        "title": "Thesis Table II — translation, number of local optima",
        "rows": [("Sports hall", "2", "5", "4"), ("Photo room", "3", "1", "2")],
    },
    "III": {
        "title": "Thesis Table III — Cyberzoo (real imagery, 25 places, 64×36)",
        "rows": [(label, *(f"{THESIS_TABLE_III[r][key]:g}{unit}" for r in ("raw", "textons", "hsv")))
                 for label, key, unit in _TABLE_III_ROWS],
    },
}


ROUTES = ("straight", "turns", "alternating", "half-circle")
MARKER = ".famcli-results"


@dataclass
class Plan:
    """Sizes of the reproduction: the full run, or the reduced one CI checks."""

    grid: int = 5
    translation_grid: int = 7
    routes: tuple[str, ...] = ROUTES
    route_length_m: float = 4.0
    trials: int = 3
    render_size: str = "160x90"
    patches_per_image: int = 2000
    homing_representations: str = "raw,textons,hsv"
    memory: str = "both"
    noise_deg_per_sqrt_s: float = 5.0  # heading noise per unit time (5° per step at 1 Hz)
    polyhaven_step_deg: float = 5.0
    # Thesis Table I/II scenes (famcli's hall and photo room after the thesis's description, §V):
    # frames 3:2 as the thesis's 480×320, textons on 240×160 frames, raw 48×32 (docs/validation.md).
    sim_render_size: str = "240x160"
    sim_patches_per_image: int | None = None  # None: all 236×156 patches of a 240×160 frame (the thesis)
    texton_train_frames: int = 1200  # frames of a scene its dictionary is trained on (every n-th)
    hall_grid: str = "11x21"  # 231 places (thesis Fig. 8)
    hall_spacing_m: float = 2.9  # 3 m would stand the outer ring on the walls (docs/validation.md)
    # Table II's grids cover each room as the thesis's did ("matched against views from the entire room"):
    # the places of the rotation grid, one still each.
    hall_translation_grid: str = "11x21"
    hall_translation_spacing_m: float = 2.9
    sim_room_grid: int = 9  # 81 places, 1 m apart (thesis Fig. 9)
    sim_room_translation_grid: int = 9
    ablation_grid: int = 3  # about this many places a side, spread over each scene's grid, re-rendered per ablation
    ablations: str = "all"  # "all", or "blur": motion blur only (QUICK)
    hall_routes: tuple[str, ...] = ("turns", "alternating", "half-circle")
    hall_route_length_m: float = 20.0
    hall_trials: int = 8  # replicated trials per model and route, each with its own heading noise (Wilson CI)
    homing_ablations: tuple[str, ...] | str = "all"  # famcli.reproduction.homing_study's ablations to fly
    before_trials: int = 10  # famcli 0.1's setup re-flown with its own 10 trials
    # The thesis's closed loop (§VII): home at x = 4 m, y = 12 m, routes of ≈ 20 m (famcli.reproduction.homing_study).
    homing_rate: str = "thesis"  # --rate: the thesis's 1 / 5 / 20 Hz for textons / raw / HSV


FULL = Plan(trials=5)
QUICK = Plan(grid=3, translation_grid=5, routes=("straight", "half-circle"), route_length_m=3.0, trials=1,
             render_size="128x72", patches_per_image=500, memory="both", hall_grid="3x5", hall_spacing_m=6.0,
             hall_translation_grid="3x5", hall_translation_spacing_m=6.0, sim_room_grid=3, sim_room_translation_grid=3, sim_render_size="120x80",
             sim_patches_per_image=None, texton_train_frames=300, ablations="blur", hall_routes=("turns",),
             hall_route_length_m=10.0, hall_trials=2, homing_ablations=("rate-5hz",), before_trials=2)


#: The smoothing reading that reproduces the shape of the thesis's Figs. 10–12 (docs/analyze-rotation.md).
THESIS_SMOOTHING = ("--smoothing", "matlab")


def _smoothing_paragraph(readings: dict, offsets: dict | None = None) -> str:
    """Which reading reproduces Fig. 10's rise and fall, from this run's own BoA-vs-span numbers."""
    from famcli.report import OVER_SMOOTHED_SPAN

    def rises_and_falls(method: str) -> bool:
        over = f"{OVER_SMOOTHED_SPAN:g}"
        # the best span lies below 70 and the curve has fallen from it by 70
        return all(float(max(b, key=lambda k: (b[k], -float(k)))) < OVER_SMOOTHED_SPAN and b[over] < max(b.values())
                   for b in readings[method].values())

    def shape(method: str, unit: str) -> str:
        parts = []
        for rep, by_span in readings[method].items():
            best = max(by_span, key=lambda k: (by_span[k], -float(k)))
            parts.append(f"{rep} {by_span['0']:.1f} % → {by_span[best]:.1f} % at {best}{unit} → "
                         f"{by_span[f'{OVER_SMOOTHED_SPAN:g}']:.1f} % at {OVER_SMOOTHED_SPAN:g}{unit}")
        return "; ".join(parts)

    matlab, circular = rises_and_falls("matlab"), rises_and_falls("circular")
    if matlab and not circular:
        verdict = ("Only the span counted in samples (MATLAB's reading) rises and falls as the thesis's figures do. "
                   "That suggests — an inference from the curves' shape, not something the thesis states — that its "
                   "\"≈30\" counts samples of 5°, i.e. 150°.")
    else:
        verdict = (f"In this run the MATLAB reading {'rises and falls' if matlab else 'does not rise and fall'} for "
                   f"every representation and the circular reading {'does' if circular else 'does not'}: this run "
                   "alone does not single out one reading.")
    return ("**Which smoothing reproduces Fig. 10.** The thesis's Figs. 10–12 rise to a best span of about 30 and "
            "fall by 70. Recomputed from this run's own unsmoothed sports-hall curves (BoA without smoothing → at the "
            f"best span → at {OVER_SMOOTHED_SPAN:g}): MATLAB `smooth(y, span)`, span in samples of 5°: "
            f"{shape('matlab', ' samples')}; circular moving average, span in degrees: {shape('circular', '°')}. "
            + verdict + " The rotation tables and figures here use the MATLAB reading (`--smoothing matlab`); "
            "docs/analyze-rotation.md has the measurements.\n" + (_offsets_table(readings["matlab"], offsets)
                                                                   if offsets else ""))


def _offsets_table(boa: dict, offsets: dict) -> str:
    """BoA beside the smoothed curve's peak offset from the trained heading, at each span (MATLAB reading)."""
    reps = [r for r in ("raw", "textons", "hsv") if r in boa and r in offsets]
    spans = sorted(boa[reps[0]], key=float)
    rows = [(s, *(c for r in reps for c in (f"{boa[r][s]:.1f}", f"{offsets[r][s]:.0f}"))) for s in spans]
    header = ["span [samples]"] + [c for r in reps for c in (f"{r} BoA [%]", f"{r} peak offset [°]")]
    return ("\n*Sports hall, MATLAB reading: BoA of the mean over places and the median offset of each place's "
            "smoothed peak from the trained heading; where the peak has moved, the BoA describes another heading*\n\n"
            + markdown_table(header, rows))


def _famcli(*args: object) -> None:
    """Run one famcli command in-process; a user error stops the reproduction with its message."""
    from famcli.cli.runner import CommandError, run_command

    argv = [str(a) for a in args]
    info(f"$ famcli {' '.join(argv)}")
    try:
        run_command(argv)
    except CommandError as exc:
        raise FamcliError(f"step `famcli {' '.join(argv)}` failed: {exc}") from None


def _read_md(path: Path) -> str:
    """A table.md without its own top-level title (the report gives one)."""
    text = path.read_text()
    return "\n".join(l for l in text.splitlines() if not l.startswith("# ")).strip() + "\n"


def _figures(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.png"))


def _figure_md(report_dir: Path, fig: Path, caption: str) -> str:
    return f"![{caption}]({fig.relative_to(report_dir).as_posix()})\n\n*{caption}*\n"


FIGURE_CAPTIONS = {
    "fig16": "mirrors thesis Fig. 16 (Fig. 8/9 in simulation): mean familiarity curve, ±2σ band, example curves",
    "fig06": "mirrors thesis Fig. 6: one place's curve with its BoA bounds and mean line",
    "fig10": "mirrors thesis Figs. 10/12: BoA against smoothing span",
    "fig11": "mirrors thesis Fig. 11: curves smoothed at chosen spans",
    "fig17": "mirrors thesis Fig. 17 (Figs. 13/14 in simulation): familiarity map with steepest-ascent arrows",
    "fig13": "mirrors thesis Figs. 13/14/17: familiarity map with steepest-ascent arrows",
    "fig18": "mirrors thesis Figs. 18–20: trained route and homing paths",
    "fig19": "mirrors thesis Figs. 18–20: trained route and homing paths",
    "fig20": "mirrors thesis Figs. 18–20: perfect memory beside Infomax",
    "homing": "mirrors thesis Figs. 18–20: trained route, homing paths per representation, perfect memory beside Infomax",
    "open-loop": "heading error along the route (open loop)",
    "textons-histogram": "mirrors thesis Fig. 5c: one frame and its texton histogram",
    "textons": "mirrors thesis Fig. 5b: the texton dictionary",
    "preview": "views of the rendered photo room (the embedded default arena)",
}


def _caption(fig: Path) -> str:
    for key, text in FIGURE_CAPTIONS.items():
        if fig.name.startswith(key):
            return f"{fig.name} — {text}"
    return fig.name


def measure_rates(homing_dir: Path) -> list[tuple[str, ...]]:
    """Control-loop step rates of each model of one homing run, beside the thesis's rates (like with like).

    A step is what the agent computes once per control period: one window-strategy decision, the encoding
    and familiarity of every window of the forward view (rendering excluded). The rate is 1 / the step time
    ``simulate homing`` times before flying (``run.json`` ``step_time_s``: median of 5 after a warm-up, what
    ``--rate auto`` uses); beside it the mean time per step while flying (``trials.csv``: encode + score +
    decide, median over trials), which also carries the load of the parallel trials and of the machine.
    """
    import pandas as pd

    from famcli.homing.experiment import THESIS_RATES_HZ

    run_json = json.loads((homing_dir / "run.json").read_text())
    params = run_json["parameters"]
    cam = params["camera"]
    trials = pd.read_csv(homing_dir / "trials.csv")
    rows = []
    for key, step_s in run_json["step_time_s"].items():
        rep, memory, strategy = key.split("/")
        model = params["models"][key]
        g = trials[(trials.representation == rep) & (trials.memory == memory) & (trials.strategy == strategy)]
        flown_ms = float((g["encode_ms"] + g["score_ms"] + g["decide_ms"]).median())
        size = model["representation"].get("size")
        what = {"raw": f"{size[0]}×{size[1]} px" if size else "raw",
                "textons": "all 5×5 patches" if model["representation"].get("patches_per_image") is None
                else f"{model['representation']['patches_per_image']} patches",
                "hsv": "25 + 25 bins"}.get(rep, rep)
        thesis = THESIS_RATES_HZ.get(rep)
        rate = 1.0 / step_s
        rows.append((rep, memory, what, f"{cam['width']}×{cam['height']}, {model['stored_views']} views",
                     f"{step_s * 1e3:.2f} ms", f"{flown_ms:.2f} ms ({int(g['steps'].sum()):,} steps)",
                     f"{rate:,.0f} Hz", f"≈{thesis:g} Hz" if thesis else "—",
                     f"{rate / thesis:,.0f}×" if thesis else "—"))
    return rows


def _compact_homing_table(d: Path) -> str:
    """One homing run per representation × memory: success at each radius, closest approach, share flown."""
    import pandas as pd

    t = pd.read_csv(d / "table.csv")
    rows = []
    for _, r in t.iterrows():
        cells = [f"{r[f'within_{x:g}m_rate']:.0%} ({r[f'within_{x:g}m_ci95_low']:.0%}–"
                 f"{r[f'within_{x:g}m_ci95_high']:.0%})" if f"within_{x:g}m_rate" in r.index else "—"
                 for x in (0.5, 1.0, 2.0)]
        rows.append((r.representation, r.memory, f"{r.rate_hz:g}", f"{int(r.trials)}", *cells,
                     f"{r.min_distance_m:.2f}", f"{r.route_flown_share:.0%}", f"{r.mean_route_distance_m:.2f}"))
    return markdown_table(["representation", "memory", "rate [Hz]", "trials", "≤ 0.5 m (95 % CI)", "≤ 1 m",
                           "≤ 2 m", "closest [m], mean", "route flown, mean", "distance to route [m], mean"], rows)


def _homing_section(report_dir: Path, homing_dirs: list[tuple[str, Path]], study=None) -> str:
    from famcli.reproduction.homing_study import homing_summary, homing_tables
    from famcli.reproduction.notes import homing_setup_note

    parts = []
    if study is not None:
        df, setups, study_dir = study
        results, ablations = homing_tables(df, setups)
        parts += ["### Sports hall: the thesis's closed loop", ""] + [line + "\n" for line in homing_summary(df, setups)]
        parts += [homing_setup_note(study_dir, setups), "",
                  "*Per route: the thesis's words beside famcli's noise-free flight and its replicated trials*", "",
                  results, "",
                  "- Success at a radius is judged from the same flights (closest approach; a flight stops at "
                  "0.5 m, so a larger radius is told by its closest approach). “agrees?” sets the thesis's home / "
                  "not home against the replicated trials within 1 m: yes when the Wilson interval lies on the "
                  "thesis's side of 50 %, no when it lies on the other, unclear when it holds 50 %; — where the "
                  "thesis only compares methods. The thesis judges by eye from its figures.", "",
                  "*Ablations on the turns route (Fig. 18), perfect memory, the replicated trials' seeds: each row "
                  "one change; Δ is its success within 1 m minus the replicated setup's, with Newcombe's 95 % "
                  "interval; **moves** where that interval excludes 0*", "", ablations, ""]
        for name in ("thesis", "replicated"):
            for fig in sorted((study_dir / name).glob("*/homing.png")):
                parts.append(_figure_md(report_dir, fig, f"{fig.parent.name} route, {name} — mirrors thesis Figs. "
                                                         "18–20: trained route (blue) and homing paths"))
    for label, d in homing_dirs:
        parts.append(f"### Homing: {label}\n\n" + homing_setup_note(d) + "\n\n" + _compact_homing_table(d))
        for fig in _figures(d):
            parts.append(_figure_md(report_dir, fig, _caption(fig)))
    return "\n".join(parts)


#: Thesis figure numbers of each scene's figures (Cyberzoo: Figs. 16/17; simulation: hall 8/10/13, room 9/12/14).
_SCENE_FIGURES = {
    "cyberzoo": {"fig16": "Fig. 16", "fig06": "Fig. 6", "fig10": "Fig. 10 (its Cyberzoo counterpart)",
                 "fig11": "Fig. 11", "fig17": "Fig. 17"},
    "hall": {"fig16": "Fig. 8", "fig10": "Fig. 10", "fig11": "Fig. 11", "fig17": "Fig. 13"},
    "room": {"fig16": "Fig. 9", "fig10": "Fig. 12", "fig17": "Fig. 14"},
}

_FIGURE_WHAT = {"fig16": "mean familiarity curve, ±2σ band, example curves",
                "fig06": "one place's curve with its BoA bounds and mean line",
                "fig10": "BoA against smoothing span", "fig11": "curves smoothed at chosen spans",
                "fig17": "familiarity map at one heading with steepest-ascent arrows"}


def _scene_caption(scene: str, fig: Path) -> str:
    key = next((k for k in _FIGURE_WHAT if fig.name.startswith(k)), None)
    if key is None:
        return _caption(fig)
    thesis = _SCENE_FIGURES[scene].get(key)
    return f"{fig.name} — {_FIGURE_WHAT[key]}" + (f" (mirrors thesis {thesis})" if thesis else "")


#: Warnings the design expects on every run: (pattern, as the report shows it, why). Each is printed the first
#: time only and listed once in REPORT.md with how often it came.
EXPECTED_WARNINGS = (
    (r"representation: resizing \d+x\d+ frames to 16x12 changes the aspect ratio",
     "representation: resizing … frames to 16x12 changes the aspect ratio",
     "Infomax on raw pixels takes the thesis's 16×12 (§VII) of a stored third that is taller than wide: the "
     "view is stretched, as the thesis's must have been."),
    (r"hsv: a frame keeps only [\d.]+ % of its pixels", "hsv: a frame keeps only … % of its pixels",
     "HSV counts only pixels of saturation ≥ 0.2 (the thesis's threshold); grey walls and dark views keep few, "
     "which is what the representation measures."),
)


class _ExpectedWarnings(logging.Filter):
    """Lets the first of each expected warning through and counts the rest (REPORT.md lists them)."""

    def __init__(self) -> None:
        super().__init__()
        self.counts = {shown: 0 for _, shown, _ in EXPECTED_WARNINGS}

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.WARNING:
            return True
        message = record.getMessage()
        for pattern, shown, _ in EXPECTED_WARNINGS:
            if re.search(pattern, message):
                self.counts[shown] += 1
                if self.counts[shown] == 1:
                    record.msg = f"{message} (expected; said once, listed in REPORT.md)"
                    record.args = ()
                    return True
                return False
        return True


def _tally_numbers(text: str) -> tuple[int, int]:
    """(agree, total) over every comparison table row of a report's text."""
    rows = re.findall(r"^\|[^|\n]+\|[^|\n]+\|[^|\n]+\| (yes|no) \|$", text, flags=re.M)
    return sum(r == "yes" for r in rows), len(rows)


def _intro(out: Path, plan: Plan, sections: dict) -> list[str]:
    from famcli.reproduction.notes import photo_count, read_run

    rec = read_run(sections["recording"])
    world = rec["inputs"]["world"]
    lay = rec["parameters"]["layout"]
    tgrid = lay["translation_grid"] if isinstance(lay["translation_grid"], list) else [lay["translation_grid"]] * 2
    grid = lay["grid"] if isinstance(lay["grid"], list) else [lay["grid"]] * 2
    return [
        "Everything below was computed by `make reproduce` on this machine from the embedded photo room "
        f"({photo_count(world)} real photographs from scikit-image's data on the walls of a "
        f"{world['size_m'][0]:g}×{world['size_m'][1]:g}×{world['size_m'][2]:g} m room), rendered as a Cyberzoo-style "
        f"recording ({grid[0]}×{grid[1]} rotation videos, {lay['headings']} headings each, a {tgrid[0]}×{tgrid[1]} "
        "translation grid, routes as ROS 2 bags) and read back through `famcli extract video` and "
        "`famcli extract bag`; and from famcli's sports hall and photo room, rendered after the thesis's description "
        "of its SmartUAV scenes.",
        "The thesis's Cyberzoo recordings are not public and its SmartUAV scenes are not available, so the numbers "
        "are set beside the thesis's, not expected to equal them. The rendered arenas have no motion blur, rolling "
        "shutter, flicker or drift (all off by default in `datasets render`) and their walls are flat boxes. Metric "
        "definitions are in docs/method.md; every number below is read from the commands' own output files.",
    ]


def write_report(out: Path, plan: Plan, sections: dict, timings: dict[str, float], data_dir: Path | None) -> Path:
    """Assemble REPORT.md (and REPORT.html with the figures inline)."""
    from famcli.reproduction.conclusions import claims_table, evaluate_claims, load_evidence, tally, Verdict
    from famcli.reproduction.homing_study import homing_headline
    from famcli.reproduction.notes import scene_setup_note

    rot, trans = out / "rotation", out / "translation"
    ablations = sections.get("ablations", {})
    work = out / "work"
    body = [
        "## Rotation in the Cyberzoo layout (thesis Table III, Figs. 6, 10, 11, 16)",
        "",
        _comparison_block("III", rot, trans, "photo room in the Cyberzoo layout", _TABLE_III_OPTIMA,
                          ablations.get("cyberzoo", []),
                          [scene_setup_note("Table III", sections["recording"], rot, trans,
                                            thesis="25 places on a 5×5 m grid of the Cyberzoo, 72 headings, raw "
                                                   "64×36 (Fig. 16), translation stills 64×48 (Fig. 17).")]),
    ]
    for fig in _figures(rot):
        body.append(_figure_md(out, fig, _scene_caption("cyberzoo", fig)))
    body += ["## Rotation in the simulated scenes (thesis Table I, Figs. 8–12)", "",
             "famcli's sports hall and photo room are rendered after the thesis's description of its SmartUAV "
             "scenes (§V: a 30×60 m hall with two orange poles on its centre line; a grey 10×10 m room with "
             "framed photographs); the SmartUAV scenes themselves are not available.", "",
             _comparison_block("I-sports-hall", out / "sports-hall" / "rotation", None, "sports hall", None,
                               ablations.get("sports-hall", []),
                               [scene_setup_note("Table I (sports hall)", work / "sports-hall",
                                                 out / "sports-hall" / "rotation",
                                                 thesis="231 places (Fig. 8: 11×21, which is 3 m apart over the whole "
                                                        "hall although the text says \"1 meter\"; 3 m would stand the "
                                                        "outer ring on the walls, so famcli keeps it 0.5 m inside), "
                                                        "480×320 SmartUAV frames, raw 48×32, textons on all 36,816 "
                                                        "patches of a 240×160 frame (Fig. 5).")])]
    for fig in _figures(out / "sports-hall" / "rotation"):
        if fig.name.startswith(("fig16", "fig10", "fig11")):
            body.append(_figure_md(out, fig, "sports hall — " + _scene_caption("hall", fig)))
    if "hsv_ablation" in sections:
        body.append(sections["hsv_ablation"])
    body += [_comparison_block("I-photo-room", out / "photo-room-48x32" / "rotation", None, "photo room", None,
                               ablations.get("photo-room-48x32", []),
                               [scene_setup_note("Table I (photo room)", work / "photo-room-48x32",
                                                 out / "photo-room-48x32" / "rotation",
                                                 thesis="81 places 1 m apart (Fig. 9), 480×320 frames, raw 48×32.")])]
    for fig in _figures(out / "photo-room-48x32" / "rotation"):
        if fig.name.startswith(("fig16", "fig10")):
            body.append(_figure_md(out, fig, "photo room — " + _scene_caption("room", fig)))
    if "smoothing_readings" in sections:
        body += [_smoothing_paragraph(sections["smoothing_readings"], sections.get("smoothing_offsets"))]
    body += ["## Translation (thesis Table II, Figs. 13, 14, 17)", "", _table_ii_block(out, ablations, plan)]
    for folder, scene, label in ((out / "sports-hall" / "translation", "hall", "sports hall"),
                                 (out / "photo-room-48x32" / "translation", "room", "photo room"),
                                 (trans, "cyberzoo", "photo room, Cyberzoo layout")):
        for fig in _figures(folder):
            body.append(_figure_md(out, fig, f"{label} — " + _scene_caption(scene, fig)))
    if "polyhaven" in sections:
        ph = sections["polyhaven"]
        body += ["## Real imagery: rotation at the 12 Poly Haven places", "",
                 f"Panoramas from `{data_dir}`, cut into 72 pinhole views each by `famcli extract panorama`.", "",
                 _comparison_block("III", ph, None, "12 Poly Haven places", None, [],
                                   ["views 160×90 (hfov 90°) cut from still panoramas; raw 64×36, textons on all "
                                    "patches, the photo room's dictionary"],
                                   why_none="views cut from a still panorama: nothing was rendered to ablate")]
        for fig in _figures(ph):
            if fig.name.startswith("fig16"):
                body.append(_figure_md(out, fig, _caption(fig)))
    if "panorama_room" in sections:
        pr = sections["panorama_room"]
        body += [f"## Real imagery: rotation in a panorama-room arena ({sections.get('panorama_room_name', '')})", "",
                 _read_md(pr / "table.md")]
    body += ["## Homing (thesis §VII, Figs. 18–20)", "",
             _homing_section(out, sections["homing"], sections.get("homing_study"))]
    body += ["## Speed of each representation: control-loop step rates on this machine", "",
             "One control step of the window strategy: encode every window of the forward view and score it "
             "against the memory (rendering excluded), sports hall, turns route, the thesis's setup: timed before "
             "flying (`run.json` `step_time_s`, median of 5; the step rate is its inverse) and per step while flying "
             "(`trials.csv`, median over trials), beside the rates the thesis's closed loop ran at in SmartUAV on a "
             "2016 laptop (§VII; those include its simulator). famcli's windows share one encoding of the image "
             "(texton labels and HSV bins once per pixel).", "",
             markdown_table(["representation", "memory", "input", "camera, stored views", "time per step",
                             "per step while flying", "step rate", "thesis rate", "famcli / thesis"],
                            sections["rates"])]
    cpu = sections.get("cpu_s", {})
    body += ["## Wall time", "",
             "CPU seconds count this process, its finished children and its live worker processes.", "",
             markdown_table(["step", "seconds", "CPU seconds"],
                            [(k, f"{v:.1f}", f"{cpu.get(k, float('nan')):.1f}") for k, v in timings.items()]),
             "", "## Warnings the design expects", "",
             "Each is printed the first time it comes in a run and only counted after that; none is a fault of the run:", ""]
    counts = sections.get("warning_counts", {})
    body += [f"- `{shown}` ({counts.get(shown, 0)} time{'s' if counts.get(shown, 0) != 1 else ''} in this run): {why}"
             for _, shown, why in EXPECTED_WARNINGS]
    body_text = "\n".join(body)
    homing = sections.get("homing_study")
    from famcli.reproduction.homing_study import load_trials

    evidence = load_evidence(out, {"hall": sections.get("smoothing_readings", {}).get("matlab", {})},
                             homing[0] if homing else None, load_trials(homing[2]) if homing else None)
    claims = evaluate_claims(evidence)
    counts = tally(claims)
    agree, total = _tally_numbers(body_text)
    head = ["# famcli — reproduction of van Dalen (2016)'s validation", "",
            f"**Numbers:** {agree} of {total} of the thesis's numbers agree with famcli's (each thesis value "
            "inside famcli's 95 % interval, or a count of local optima within famcli's range over the definitions). "
            f"**Conclusions:** of {len(claims)} qualitative claims of the thesis (§§V–IX), "
            f"{counts[Verdict.REPRODUCED]} reproduced, {counts[Verdict.NOT_REPRODUCED]} not reproduced, "
            f"{counts[Verdict.CANNOT_TELL]} cannot tell (table below).", ""]
    if homing:
        head += ["**Homing** (sports hall, the thesis's setup; section Homing): " + homing_headline(homing[0], homing[1]),
                 ""]
    head += [f"Run time {sum(timings.values()):.0f} s on this machine; the steps are timed at the end.", ""]
    head += _intro(out, plan, sections) + [""]
    head += ["## The thesis's conclusions, claim by claim", "",
             "Each row: the claim as the thesis makes it, what this run measured (differences with their 95 % "
             "intervals: bootstrap over places, Wilson or Newcombe over homing trials), and the verdict: reproduced "
             "when the interval lies on the claim's side, not reproduced when it lies on the other, cannot tell when "
             "it holds both or the run lacks the data (docs/validation.md has the rules).", "",
             claims_table(claims), "",
             _figure_md(out, out / "arena-preview.png", "views of the rendered photo room (the embedded default arena)"),
             _figure_md(out, out / "sports-hall-preview.png",
                        "views of famcli's rendered sports hall (after the thesis's description of its SmartUAV hall)"),
             "## Textons (thesis Fig. 5)", "",
             _figure_md(out, out / "textons.png", "mirrors thesis Fig. 5b: the 50 textons (5×5) trained on the arena"),
             _figure_md(out, out / "textons-histogram.png", "mirrors thesis Fig. 5c: one frame and its texton histogram")]
    report = out / "REPORT.md"
    report.write_text("\n".join(head) + "\n" + body_text + "\n")
    (out / "conclusions.json").write_text(json.dumps(
        [{"section": c.section, "claim": c.claim, "evidence": c.evidence, "verdict": c.verdict.value} for c in claims],
        indent=2, ensure_ascii=False) + "\n")
    _write_html(report)
    return report


def _write_html(report_md: Path) -> Path:
    import markdown

    html_body = markdown.markdown(report_md.read_text(), extensions=["tables"])

    def inline(match: re.Match) -> str:
        src = match.group(1)
        path = report_md.parent / src
        if path.is_file():
            data = base64.b64encode(path.read_bytes()).decode()
            return f'src="data:image/png;base64,{data}"'
        return match.group(0)

    html_body = re.sub(r'src="([^"]+\.png)"', inline, html_body)
    style = ("body{font-family:sans-serif;max-width:960px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:3px 8px}"
             "img{max-width:100%}")
    path = report_md.with_suffix(".html")
    path.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>famcli reproduction</title>"
                    f"<style>{style}</style></head><body>{html_body}</body></html>\n")
    return path


def verify_results(out: Path) -> list[str]:
    """Check a results folder: the report exists, every table has rows, every figure is a non-blank PNG.

    Returns the problems found (empty when all is well).
    """
    import cv2

    problems = []
    report = out / "REPORT.md"
    if not report.is_file() or not (out / "REPORT.html").is_file():
        return [f"{report} or REPORT.html is missing"]
    text = report.read_text()
    for table in re.findall(r"((?:^\|.*\|\n)+)", text, flags=re.M):
        body = table.strip().splitlines()[2:]
        if not body or all(not c.strip() for row in body for c in row.strip("|").split("|")[1:]):
            problems.append(f"a table in REPORT.md has no rows: {table.splitlines()[0]}")
        for row in body:
            cells = [c.strip() for c in row.strip("|").split("|")]
            if any(c in ("", "nan", "NaN") for c in cells[1:]):
                problems.append(f"a table row in REPORT.md has empty cells: {row}")
    problems += _check_comparisons(text)
    problems += _check_first_screen(text, out)
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text)
    if not figs:
        problems.append("REPORT.md shows no figures")
    for rel in figs:
        img = cv2.imread(str(out / rel))
        if img is None:
            problems.append(f"figure {rel} is not a readable PNG")
        elif img.std() < 1.0 or _n_colours(img) < 8:
            problems.append(f"figure {rel} is blank")
    return problems


def _check_first_screen(text: str, out: Path) -> list[str]:
    """The first screen has both tallies, and the conclusions table one row per claim with a verdict."""
    problems = []
    first = "\n".join(text.splitlines()[:8])
    for word in ("**Numbers:**", "**Conclusions:**"):
        if word not in first:
            problems.append(f"the first screen of REPORT.md has no {word} tally")
    claims_file = out / "conclusions.json"
    if not claims_file.is_file():
        return problems + ["conclusions.json is missing"]
    claims = json.loads(claims_file.read_text())
    verdicts = ("reproduced", "not reproduced", "cannot tell")
    for c in claims:
        if c["verdict"] not in verdicts or f"| {c['claim']} ({c['section']}) |" not in text:
            problems.append(f"the conclusions table lacks the claim or its verdict: {c['claim']}")
    return problems


def _check_comparisons(text: str) -> list[str]:
    """Every comparison table has the thesis, famcli with its interval and an agreement, and every "no" a line under it."""
    from famcli.report.comparison import COMPARISON_HEADER

    header = "| " + " | ".join(COMPARISON_HEADER) + " |"
    problems = []
    chunks = text.split(header)
    if len(chunks) < 2:
        return ["REPORT.md has no comparison table (" + header + ")"]
    for chunk in chunks[1:]:
        lines = chunk.strip().splitlines()[1:]  # past the |---| line
        n_rows = next((i for i, l in enumerate(lines) if not l.startswith("|")), len(lines))
        rows, after = lines[:n_rows], "\n".join(lines[n_rows:]).split("\n## ")[0]
        if not rows:
            problems.append("a comparison table has no rows")
        for row in rows:
            cells = [c.strip() for c in row.strip("|").split("|")]
            if len(cells) != 4 or cells[3] not in ("yes", "no"):
                problems.append(f"a comparison row is not metric | thesis | famcli (95 % CI) | agrees?: {row}")
            elif not re.search(r"\(.+\)", cells[2]):
                problems.append(f"a comparison row has no interval (nor says one map): {row}")
            elif cells[3] == "no" and f"- **{cells[0]}** " not in after:
                problems.append(f"a disagreement has no line saying why (or unexplained): {cells[0]}")
    return problems


def _n_colours(img: np.ndarray) -> int:
    packed = (img[..., 0].astype(np.uint32) << 16) | (img[..., 1].astype(np.uint32) << 8) | img[..., 2]
    return int(np.unique(packed).size)


@dataclass
class _Run:
    """One reproduction in progress: where it writes, what it has made, how long each step took."""

    out: Path
    plan: Plan
    timings: dict[str, float] = field(default_factory=dict)
    cpu: dict[str, float] = field(default_factory=dict)  # CPU seconds of each step (this process and its workers)
    sections: dict = field(default_factory=dict)
    homing_dirs: list[tuple[str, Path]] = field(default_factory=list)

    @property
    def work(self) -> Path:
        return self.out / "work"

    @contextmanager
    def step(self, name: str) -> Iterator[None]:
        info(f"\n== {name}")
        t0, c0 = time.perf_counter(), _cpu_seconds()
        try:
            yield
        finally:
            self.timings[name] = time.perf_counter() - t0
            self.cpu[name] = _cpu_seconds() - c0


def _cpu_seconds() -> float:
    """CPU time of this process, its finished children and its live worker processes (joblib's loky workers
    outlive a step, so the kernel's count of reaped children alone misses them); a loaded machine stretches
    wall time, not this."""
    import resource

    import psutil

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    live = 0.0
    for child in psutil.Process().children(recursive=True):
        try:
            t = child.cpu_times()
            live += t.user + t.system
        except psutil.Error:  # it ended while being read: the kernel counts it among the reaped
            pass
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime + live


def _start(out: Path) -> None:
    """Make ``out`` empty, replacing only a folder an earlier reproduction made."""
    if out.exists():
        # Only a folder this command made is replaced: never delete what someone else put there.
        if out.is_dir() and ((out / MARKER).is_file() or not any(out.iterdir())):
            shutil.rmtree(out)
        else:
            raise ParameterError("out", f"{out} exists and is not a famcli results folder (no {MARKER}): "
                                        "choose another out (RESULTS=… with make)")
    (out / "work").mkdir(parents=True)
    (out / MARKER).write_text("made by famcli.reproduce; the whole folder is replaced by the next run\n")


def _extract_rotation(recording: Path, arena: Path) -> None:
    """The rendered turns as a dataset, through ``famcli extract video`` as a user's videos go."""
    _famcli("extract", "video", *sorted((recording / "rotation").glob("*.mp4")), "-o", arena, "--rotation",
            "--placements", recording / "rotation" / "placements.csv", "--hfov", 90)


def _photo_room(r: _Run) -> dict[str, Path]:
    """Render the photo room, extract it, train textons, analyse rotation and translation."""
    plan, work, out = r.plan, r.work, r.out
    rec, arena, textons = work / "recording", work / "arena", work / "textons.npz"
    with r.step("render photo room (Cyberzoo layout)"):
        _famcli("datasets", "render", "photo-room", "-o", rec, "--layout", "cyberzoo", "--grid", plan.grid,
                "--translation-grid", plan.translation_grid, "--routes", ",".join(plan.routes),
                "--route-length-m", plan.route_length_m, "--size", plan.render_size, "--seed", 0, "--jobs", 2)
    with r.step("extract rotation videos"):
        _extract_rotation(rec, arena)
    routes = {}
    with r.step("extract route bags"):
        for kind in plan.routes:
            routes[kind] = work / "routes" / kind
            routes[kind].parent.mkdir(exist_ok=True)
            # a ROS 2 bag is a folder
            _famcli("extract", "bag", rec / "routes" / kind, "-o", routes[kind], "--topic", "/camera/image",
                    "--pose-topic", "/pose")
    with r.step("train textons"):
        _famcli("train-textons", arena, "-o", textons, "--seed", 0, "--patches-per-image", plan.patches_per_image)
    with r.step("analyze rotation"):
        _famcli("analyze", "rotation", *THESIS_SMOOTHING, arena, "-o", out / "rotation", "--textons", textons, "--jobs", 2)
    with r.step("analyze translation"):
        _famcli("analyze", "translation", rec / "translation", "-o", out / "translation", "--textons", textons,
                "--raw-size", "64x48")
        # Table III's ablations (rotation and translation) run here, after both of its analyses.
        _ablations(r, "cyberzoo", {"recording": rec, "textons": textons})
    return {"recording": rec, "arena": arena, "textons": textons, **{f"route:{k}": v for k, v in routes.items()}}


@dataclass(frozen=True)
class _Scene:
    """One simulated scene of thesis Tables I and II, as ``datasets render`` lays it out."""

    key: str  # results folder
    world: str
    grid: str
    spacing_m: float
    translation_grid: int
    translation_spacing_m: float | None
    label: str
    # Table I's simulator frames are written as a dataset (SmartUAV's were never video-compressed);
    # the Cyberzoo scene's turns are videos, extracted as a real camera's are.
    turns: str = "dataset"

    def render_args(self, size: str, turns: str | None = None, supersample: int = 1) -> list:
        args = ["--layout", "cyberzoo", "--grid", self.grid, "--spacing", self.spacing_m, "--translation-grid",
                self.translation_grid, "--routes", "none", "--size", size, "--seed", 0, "--turns", turns or self.turns,
                "--jobs", 2]
        if supersample > 1:
            args += ["--supersample", supersample]
        if self.translation_spacing_m is not None:
            args += ["--translation-spacing", self.translation_spacing_m]
        return args


def _scenes(plan: Plan) -> dict[str, _Scene]:
    return {
        "hall": _Scene("sports-hall", "sports-hall", plan.hall_grid, plan.hall_spacing_m, plan.hall_translation_grid,
                       plan.hall_translation_spacing_m, "sports hall"),
        "room": _Scene("photo-room-48x32", "photo-room", str(plan.sim_room_grid), 1.0, plan.sim_room_translation_grid,
                       1.0, "photo room"),
    }


def _train_every(n_frames: int, target: int) -> int:
    """Every how many frames the textons are trained on: about ``target`` frames of a scene."""
    return max(1, n_frames // target)


def _sim_analysis_args(plan: Plan) -> list:
    """Thesis Table I's representations: raw 48×32 from the 3:2 frame, textons on the 240×160 frame."""
    patches = [] if plan.sim_patches_per_image is None else ["--patches-per-image", plan.sim_patches_per_image]
    return ["--raw-size", "48x32", *patches]


def _simulated_scene(r: _Run, scene: _Scene) -> dict[str, Path]:
    """Render one Table I scene as datasets, train its textons, analyse rotation and translation at 48×32."""
    plan, work, out = r.plan, r.work, r.out
    rec, textons = work / scene.key, work / f"textons-{scene.key}.npz"
    arena = rec / "rotation"  # `--turns dataset`: the turns are a dataset already
    _famcli("datasets", "render", scene.world, "-o", rec, *scene.render_args(plan.sim_render_size))
    (out / scene.key).mkdir()
    n_frames = sum(1 for _ in open(arena / "frames.csv")) - 1
    # Each environment gets its own dictionary, as the thesis trained textons on its scenes.
    _famcli("train-textons", arena, "-o", textons, "--seed", 0, "--patches-per-image", plan.patches_per_image,
            "--every", _train_every(n_frames, plan.texton_train_frames))
    _famcli("analyze", "rotation", *THESIS_SMOOTHING, arena, "-o", out / scene.key / "rotation", "--textons", textons,
            *_sim_analysis_args(plan), "--jobs", 2)
    _famcli("analyze", "translation", rec / "translation", "-o", out / scene.key / "translation",
            "--textons", textons, *_sim_analysis_args(plan))
    return {"recording": rec, "arena": arena, "textons": textons}


def _photo_room_sim(r: _Run) -> dict[str, Path]:
    """The photo room as thesis Table I simulates it: 81 places, 3:2 frames, 48×32 raw."""
    with r.step("analyze photo room at the simulation size (48×32)"):  # now rendered at its own 81 places too
        room_sim = _simulated_scene(r, _scenes(r.plan)["room"])
        _ablations(r, "photo-room-48x32", room_sim)
    return room_sim


def _sports_hall(r: _Run) -> dict[str, Path]:
    """Render the sports hall (thesis Table I's other scene), extract it, train its textons, analyse it."""
    out = r.out
    with r.step("render and analyze the sports hall"):
        hall = _simulated_scene(r, _scenes(r.plan)["hall"])
        from famcli.report import write_smoothing_readings

        from famcli.report import smoothed_peak_offsets_deg

        r.sections["smoothing_readings"] = write_smoothing_readings(
            out / "sports-hall" / "rotation", out / "sports-hall" / "rotation" / "fig10-both-readings.png")
        spans = [float(k) for k in next(iter(r.sections["smoothing_readings"]["matlab"].values()))]
        r.sections["smoothing_offsets"] = smoothed_peak_offsets_deg(out / "sports-hall" / "rotation", spans, "matlab")
        _ablations(r, "sports-hall", hall)
        _hsv_ablation(r, hall)
    return hall


def _hsv_ablation(r: _Run, hall: dict[str, Path]) -> None:
    """The hall's HSV disagreement, one change at a time at the ablations' places (famcli.reproduction.hsv_ablation)."""
    from famcli.reproduction.hsv_ablation import (HSV_VARIANTS, hsv_ablation_block, render_without_photographs,
                                                  variant_metrics)

    plan = r.plan
    scene = _scenes(plan)["hall"]
    grid, spacing = _spread_grid(scene.grid, scene.spacing_m, plan.ablation_grid)
    info(f"HSV ablations of the sports hall at {grid} places {spacing:g} m apart")
    main_names = _placements(hall["recording"])
    rec = r.work / "ablations" / "sports-hall" / "no-photographs"
    rec.parent.mkdir(parents=True, exist_ok=True)
    size = tuple(int(v) for v in plan.sim_render_size.split("x"))
    no_photos = render_without_photographs(rec, grid, spacing, size)
    ab_names = {xy: name for xy, name in _placements(rec).items()}
    places = [main_names[xy] for xy in ab_names]
    results = variant_metrics(hall["arena"], places, {k: v[1] for k, v in HSV_VARIANTS.items()})
    photos = variant_metrics(no_photos, list(ab_names.values()), {"no-photographs": HSV_VARIANTS["famcli"][1]})
    results["no-photographs"] = {main_names[xy]: photos["no-photographs"][n] for xy, n in ab_names.items()}
    meanings = {k: v[0] for k, v in HSV_VARIANTS.items()}
    from famcli.reproduction.notes import photo_count, read_run

    n_photos = photo_count(read_run(hall["recording"])["inputs"]["world"])
    meanings["no-photographs"] = f"the hall re-rendered without famcli's {n_photos} photographs"
    table = _per_place(r.out / "sports-hall" / "rotation")["hsv"]
    r.sections["hsv_ablation"] = hsv_ablation_block(results, table, meanings)
    for name, per_place in results.items():  # the "why it differs" lines under Table I use them too
        if name != "famcli":
            r.sections.setdefault("ablations", {}).setdefault("sports-hall", []).append(
                {"label": f"HSV {name}", "meaning": f"HSV {meanings[name]}", "places": list(per_place),
                 "rename": {p: p for p in per_place}, "per_place": {"hsv": per_place}, "translation": None})


@dataclass(frozen=True)
class _Ablation:
    """One change to a scene, measured on places spread over its grid (and its whole translation grid)."""

    name: str  # results folder
    label: str  # as the report shows it
    meaning: str  # one line for the report's legend
    render: tuple = ()  # extra `datasets render` options
    all_patches: bool = False  # textons on every patch of the frame
    turns: str | None = None  # write the turns this way (default: as the scene does)
    supersample: int = 1  # render at this multiple of the scene's frame size, area-averaged back to it


_BLUR = _Ablation("motion-blur", "`--motion-blur 0.5`", "half of each frame's image motion smeared, as a camera "
                  "turning during its exposure", ("--motion-blur", 0.5))
_CAMERA = _Ablation("noise-jitter", "`--noise-sigma 4 --yaw-jitter-deg 2`", "sensor noise of σ = 4 grey levels and "
                    "a turn whose frames miss their 5° headings by σ = 2°", ("--noise-sigma", 4, "--yaw-jitter-deg", 2))
_THESIS_FRAMES = _Ablation("480x320", "480×320 renders", "frames rendered at the thesis's 480×320 and area-averaged "
                           "to the table's 240×160 (`datasets render --supersample 2`)", supersample=2)
_MP4 = _Ablation("mp4", "frames through MP4", "the turns written as MP4 videos and extracted with `extract video "
                 "--rotation`, as a real camera's are (the table's frames are written directly, as SmartUAV's were)",
                 turns="videos")
_THESIS_TEXTONS = _Ablation("480x320-all-patches", "480×320 renders and textons on all patches",
                            "as the 480×320 renders, and textons on every patch of the frame (the thesis's setup)",
                            supersample=2, all_patches=True)


def _ablation_plan(plan: Plan) -> dict[str, list[_Ablation]]:
    """Which ablations each table's scene gets (QUICK: motion blur only)."""
    if plan.ablations == "blur":
        return {"sports-hall": [_BLUR]}
    full = [_BLUR, _CAMERA]
    return {"sports-hall": full + [_THESIS_FRAMES, _MP4] + ([_THESIS_TEXTONS] if plan.sim_patches_per_image else []),
            "photo-room-48x32": full, "cyberzoo": full}


def _placements(recording: Path) -> dict[tuple[float, float], str]:
    import csv

    listing = recording / "rotation" / "placements.csv"
    if not listing.is_file():  # `--turns dataset`
        listing = recording / "rotation" / "places.csv"
    with open(listing, newline="") as fh:
        return {(round(float(row["x"]), 3), round(float(row["y"]), 3)): row["place"] for row in csv.DictReader(fh)}


def _ablations(r: _Run, key: str, main: dict[str, Path]) -> None:
    """Re-render one table's scene (``key``) with one change at places spread over its grid and analyse it as the table did.

    Runs inside the step of the scene it ablates (so each step's time includes its ablations).
    ``r.sections["ablations"][key]`` holds, per ablation, its label, the main run's names of the
    places it re-rendered, and its rotation and translation folders.
    """
    plan, out = r.plan, r.out
    scenes = _scenes(plan)
    n = plan.ablation_grid
    cyberzoo = _Scene("cyberzoo", "photo-room", str(plan.grid), 1.0, plan.translation_grid,
                      (plan.grid - 1) / max(1, plan.translation_grid - 1), "photo room (Cyberzoo layout)",
                      turns="videos")
    setups = {  # scene, its size, its analysis options (rotation, translation)
        "sports-hall": (scenes["hall"], plan.sim_render_size, _sim_analysis_args(plan), ["--raw-size", "48x32"]),
        "photo-room-48x32": (scenes["room"], plan.sim_render_size, _sim_analysis_args(plan), ["--raw-size", "48x32"]),
        "cyberzoo": (cyberzoo, plan.render_size, [], ["--raw-size", "64x48"]),
    }
    results: dict[str, list[dict]] = r.sections.setdefault("ablations", {})
    ablations = _ablation_plan(plan).get(key, [])
    if ablations:
        info(f"ablations of the {key} scene (why its table differs from the thesis's)")
    scene, size, rot_args, tr_args = setups[key]
    grid_ab, spacing_ab = _spread_grid(scene.grid, scene.spacing_m, n)
    small = _Scene(scene.key, scene.world, grid_ab, spacing_ab, scene.translation_grid,
                   scene.translation_spacing_m if scene.translation_spacing_m is not None else
                   (_grid_extent(scene.grid) - 1) * scene.spacing_m / max(1, _grid_extent(scene.translation_grid) - 1),
                   scene.label, scene.turns)
    main_names = _placements(main["recording"])
    rendered: dict[tuple, tuple[Path, Path]] = {}
    results[key] = []
    for ab in ablations:
        base = r.work / "ablations" / key
        base.mkdir(parents=True, exist_ok=True)
        render_key = (ab.render, ab.turns, ab.supersample)
        if render_key not in rendered:
            rec, arena = base / f"{ab.name}-recording", base / f"{ab.name}-arena"
            _famcli("datasets", "render", scene.world, "-o", rec, *small.render_args(size, ab.turns, ab.supersample),
                    *ab.render)
            if (ab.turns or scene.turns) == "videos":
                _famcli("extract", "video", *sorted((rec / "rotation").glob("*.mp4")), "-o", arena, "--rotation",
                        "--placements", rec / "rotation" / "placements.csv", "--hfov", 90)
            else:
                arena = rec / "rotation"
            # an MP4 ablation is one of the turns only (the stills are a dataset either way)
            tr = None if ab.turns else rec / "translation"
            rendered[render_key] = (rec, arena, tr)
        rec, arena, tr = rendered[render_key]
        folder = out / "ablations" / key / ab.name
        folder.mkdir(parents=True)
        args = [a for a in rot_args] if not ab.all_patches else ["--raw-size", "48x32"]
        _famcli("analyze", "rotation", arena, "-o", folder / "rotation", "--textons", main["textons"],
                *args, "--jobs", 2)
        if tr is not None:
            _famcli("analyze", "translation", tr, "-o", folder / "translation", "--textons", main["textons"],
                    *(rot_args or tr_args))
        names = [main_names.get(xy) for xy in _placements(rec)]
        if None in names:
            raise FamcliError(f"ablation {ab.name} of {key}: its places are not the main run's")
        results[key].append({"label": ab.label, "meaning": ab.meaning, "places": names,
                             "rename": dict(zip(_placements(rec).values(), names)),
                             "rotation": folder / "rotation",
                             "translation": None if tr is None else folder / "translation"})


def _spread_grid(grid: str, spacing_m: float, n: int) -> tuple[str, float]:
    """An ablation grid of about n places a side spread over the whole of ``grid``, on the main run's places.

    Every k-th place along each axis, with k = (places along the shorter side − 1) // (n − 1), so the
    ablation sees the walls and the centre as the table does (a central block would see only the centre);
    an axis whose places would fall between the main places at that step keeps fewer.
    """
    nx, ny = (int(v) for v in (str(grid).lower().split("x") * 2)[:2])
    k = max(1, (min(nx, ny) - 1) // max(1, n - 1))

    def count(m: int) -> int:
        c = (m - 1) // k + 1
        # centred on the same centre as the main grid, its places are main places when (m − 1) − (c − 1)·k is even
        while c > 1 and ((m - 1) - (c - 1) * k) % 2:
            c -= 1
        return c

    return f"{count(nx)}x{count(ny)}", spacing_m * k


def _grid_extent(grid: str) -> int:
    """Places along the shorter side of a grid given as N or NXxNY."""
    return min(int(v) for v in str(grid).lower().split("x"))


# -- comparison tables (thesis | famcli with its CI | agrees?) -------------------------------------------------

#: Rows of thesis Tables I and III: (label, per-place key, statistic over places, unit).
_ROTATION_METRICS = (("BoA average", "boa_pct", "mean", "%"), ("BoA std. dev.", "boa_pct", "std", "%"),
                     ("Peak ratio average", "peak_ratio", "mean", ""), ("Peak ratio std. dev.", "peak_ratio", "std", ""),
                     ("Correlation average", "correlation", "mean", ""),
                     ("Correlation std. dev.", "correlation", "std", ""))
_REPS = ("raw", "textons", "hsv")
_REP_LABELS = {"raw": "raw pixels", "textons": "textons", "hsv": "HSV"}


def _per_place(rotation_dir: Path) -> dict[str, dict[str, dict]]:
    return json.loads((rotation_dir / "summary.json").read_text())["per_place"]


def _stat(per_place: dict[str, dict], places, key: str, stat: str) -> float:
    from famcli.report.comparison import STATISTICS

    return float(STATISTICS[stat](np.array([per_place[p][key] for p in places], dtype=float)))


def _comparison_block(thesis_key: str, rotation_dir: Path, translation_dir: Path | None, scene: str,
                      thesis_optima: dict[str, str] | None, ablations: list[dict], notes: list[str],
                      why_none: str = "`make reproduce` without `QUICK=1` runs them") -> str:
    """One comparison table (thesis | famcli (95 % CI) | agrees?), its notes and a line under each disagreement."""
    from famcli.report.comparison import COMPARISON_HEADER, Comparison, bootstrap_ci

    thesis_rows = {row[0]: dict(zip(_REPS, row[1:])) for row in THESIS_TABLES[thesis_key]["rows"]}
    per_place = _per_place(rotation_dir)
    items = []  # (comparison, kind, rep, key, stat)
    for label, key, stat, unit in _ROTATION_METRICS:
        for rep in _REPS:
            values = [v[key] for v in per_place[rep].values()]
            value, lo, hi = bootstrap_ci(values, stat, seed=0)
            items.append((Comparison(f"{label}, {_REP_LABELS[rep]}", thesis_rows[label][rep], value, lo, hi, unit),
                          "rotation", rep, key, stat))
    if translation_dir is not None and thesis_optima:
        optima = json.loads((translation_dir / "summary.json").read_text())["local_optima"]
        for rep in _REPS:
            items.append((Comparison(f"Local optima (translation), {_REP_LABELS[rep]}", thesis_optima[rep],
                                     float(optima[rep])), "translation", rep, None, None))
    from famcli.report.tables import markdown_table

    lines = [f"*{THESIS_TABLES[thesis_key]['title']} beside famcli's {scene}*", "",
             markdown_table(list(COMPARISON_HEADER), [c.row() for c, *_ in items]), ""]
    lines += [f"- {n}" for n in notes]
    n_agree = sum(c.agrees for c, *_ in items)
    lines.append(f"- {n_agree} of {len(items)} numbers agree. Agreement: the thesis's value, ± half a unit of its "
                 "last printed digit, lies inside famcli's 95 % bootstrap interval over places (2,000 resamples, "
                 "seed 0); a count from one map agrees only when equal (docs/validation.md).")
    why = [_why_it_differs(c, kind, rep, key, stat, per_place[rep], translation_dir, ablations)
           for c, kind, rep, key, stat in items if not c.agrees]
    if why:
        lines += ["", "Why they differ (each line measured in this run; 95 % bootstrap intervals over the ablation's "
                  "places):", "", _legend(ablations, why_none)]
        lines += [f"- {w}" for w in why]
    return "\n".join(lines) + "\n"


def _legend(ablations: list[dict], why_none: str = "`make reproduce` without `QUICK=1` runs them") -> str:
    if not ablations:
        return f"No ablation of this scene was run ({why_none}).\n"
    n = len(ablations[0]["places"])
    return (f"Ablations: {n} places spread over the whole grid re-rendered with one change each and analysed as the table was "
            "(and the whole translation grid, where the change is one of rendering): "
            + "; ".join(f"{a['label']}: {a['meaning']}" for a in ablations) + ".\n")


def _why_it_differs(c, kind: str, rep: str, key: str | None, stat: str | None, per_place: dict,
                    translation_dir: Path | None, ablations: list[dict]) -> str:
    """The measured ablations for one disagreeing number, and whether any closes half the gap to the thesis."""
    from famcli.report.comparison import decimals_for

    t = c.thesis_value
    d = decimals_for((c.high - c.low) / 2, value=c.value) if c.low is not None else 0
    if not ablations:
        return f"**{c.metric}** (thesis {c.thesis}): unexplained (no ablation of this scene was run)."
    intervals: dict[str, str] = {}
    if kind == "rotation":
        from famcli.report.comparison import bootstrap_ci

        def with_ci(values: dict, names) -> tuple[float, str]:
            v, lo, hi = bootstrap_ci([values[p][key] for p in names], stat, seed=0)
            return v, f" ({lo:.{d}f}–{hi:.{d}f})"

        places = ablations[0]["places"]
        base, base_ci = with_ci(per_place, places)
        where = f"famcli {base:.{d}f}{c.unit}{base_ci} on those {len(places)} places"
        measured = []
        for ab in ablations:
            pp = (ab["per_place"] if "per_place" in ab else _per_place(ab["rotation"])).get(rep)
            if pp is None:  # an ablation of one representation (the hall's HSV)
                continue
            values = {ab["rename"][p]: v for p, v in pp.items()}
            v, intervals[ab["label"]] = with_ci(values, ab["places"])
            measured.append((ab["label"], v))
    else:
        base = c.value
        where = f"famcli's map {base:g}"
        measured = [(ab["label"], float(json.loads((ab["translation"] / "summary.json").read_text())
                                        ["local_optima"][rep])) for ab in ablations if ab["translation"] is not None]
    if not measured:
        return f"**{c.metric}** (thesis {c.thesis}): {where}; unexplained (no ablation of it was measured)."
    parts = [f"{label} {v:.{d}f}{c.unit}{intervals.get(label, '')}" for label, v in measured]
    closing = [label for label, v in measured if abs(v - t) <= abs(base - t) / 2]
    verdict = (f"{' and '.join(closing)} close{'s' if len(closing) == 1 else ''} at least half the gap to the thesis"
               if closing else "Unexplained: no measured ablation closes half the gap")
    return f"**{c.metric}** (thesis {c.thesis}): {where}; with " + ", ".join(parts) + f". {verdict}."


_TABLE_III_OPTIMA = {r: f"{THESIS_TABLE_III[r]['local_optima']:g}" for r in ("raw", "textons", "hsv")}


def _table_ii_block(out: Path, ablations: dict, plan: Plan) -> str:
    """Thesis Table II (local optima of the translation maps) beside famcli's, one row per scene and representation.

    famcli's count is shown under each definition of a local optimum (the thesis states none) and agrees when
    the thesis's count lies in the range those definitions give.
    """
    import pandas as pd

    from famcli.analysis.translation import OPTIMA_DEFINITIONS
    from famcli.reproduction.conclusions import optima_range
    from famcli.reproduction.notes import read_run
    from famcli.report.comparison import COMPARISON_HEADER

    thesis = {row[0]: dict(zip(_REPS, row[1:])) for row in THESIS_TABLES["II"]["rows"]}
    rows, detail, n_agree = [], [], 0
    wide, widths = [], []
    notes = []
    for scene, key in (("Sports hall", "sports-hall"), ("Photo room", "photo-room-48x32")):
        folder = out / key / "translation"
        counts = {rep: optima_range(pd.read_csv(folder / "map.csv"), rep) for rep in _REPS}
        for rep in _REPS:
            c = counts[rep]
            lo, hi = min(c.values()), max(c.values())
            wide.append(f"{scene.lower()} {_REP_LABELS[rep]}")
            widths.append(hi - lo)
            t = float(thesis[scene][rep])
            agrees = lo <= t <= hi
            n_agree += agrees
            rows.append((f"Local optima, {scene.lower()}, {_REP_LABELS[rep]}", thesis[scene][rep],
                         f"{lo}–{hi} (one map, {len(c)} definitions)" if lo != hi else f"{lo} (one map, every definition)",
                         "yes" if agrees else "no"))
            detail.append((scene, _REP_LABELS[rep], *(str(c[d]) for d in OPTIMA_DEFINITIONS)))
        rec = read_run(out / "work" / key)
        lay = {**rec["parameters"]["layout"], **{k: v for k, v in rec.get("summary", {}).items()
                                                 if k in ("spacing_m", "translation_spacing_m")}}
        tg = lay["translation_grid"] if isinstance(lay["translation_grid"], list) else [lay["translation_grid"]] * 2
        notes.append(f"{scene.lower()} {tg[0]}×{tg[1]} stills {lay['translation_spacing_m']:g} m apart "
                     f"(spanning {(tg[0] - 1) * lay['translation_spacing_m']:g}×{(tg[1] - 1) * lay['translation_spacing_m']:g} m)")
    lines = [f"*{THESIS_TABLES['II']['title']} beside famcli's sports hall and photo room*", "",
             markdown_table(list(COMPARISON_HEADER), rows), "",
             "- Table II setup (read from the renders' run.json): " + "; ".join(notes) + ", each map against the "
             "view at its centre, at one heading; raw 48×32, textons and HSV as in Table I (thesis: grids over the "
             "whole room, the reference at its centre).",
             f"- {n_agree} of {len(rows)} counts agree: the thesis's count lies within famcli's range over the "
             "definitions below (one map per scene: there is no interval over places)."
             + (f" Ranges as wide as {max(w for w in widths)} ({', '.join(n for n, w in zip(wide, widths) if w > 3)}) "
                "agree with almost any count: there the count says more about the definition than about the "
                "representation." if any(w > 3 for w in widths) else ""), "",
             "*Local optima of each map under each definition: strict maxima over the 8-neighbourhood or maxima "
             "within a plateau tolerance of 1 % of the map's range (a flat group counts once); optima on the grid's "
             "outer ring counted (edges in) or not (edges out)*", "",
             markdown_table(["scene", "representation", *OPTIMA_DEFINITIONS], detail)]
    why = []
    for (metric, t, _, agrees), (scene, rep_label, *_) in zip(rows, detail):
        if agrees == "no":
            key = "sports-hall" if scene == "Sports hall" else "photo-room-48x32"
            rep = next(r for r, l in _REP_LABELS.items() if l == rep_label)
            abl = [a for a in ablations.get(key, []) if a["translation"] is not None]
            measured = []
            for a in abl:
                c = optima_range(pd.read_csv(a["translation"] / "map.csv"), rep)
                measured.append(f"{a['label']} {min(c.values())}–{max(c.values())}")
            why.append(f"**{metric}** (thesis {t}): " + (("with " + ", ".join(measured) + "; "
                                                          + ("an ablation's range holds the thesis's count"
                                                             if any(_range_holds(m, float(t)) for m in measured)
                                                             else "unexplained: no measured ablation's range holds "
                                                                  "the thesis's count") + ".")
                                                         if measured else "unexplained (no ablation of this map ran)."))
    if why:
        lines += ["", "Why they differ (each line measured in this run, on the whole translation grid):", ""]
        lines += [f"- {w}" for w in why]
    return "\n".join(lines) + "\n"


def _range_holds(measured: str, value: float) -> bool:
    lo, _, hi = measured.rpartition(" ")[2].partition("–")
    return float(lo) <= value <= float(hi)


_HALL_FIGURES = {"turns": 18, "alternating": 19, "half-circle": 20}


def _homing(r: _Run, room: dict[str, Path], hall: dict[str, Path]) -> None:
    """Closed-loop homing: the sports-hall study (Figs. 18–20), the photo room, and along the recorded arena."""
    from famcli.reproduction.homing_study import StudyPlan, load_study, run_study

    plan, out = r.plan, r.out
    (out / "homing").mkdir()
    study_dir = out / "homing" / "sports-hall"
    with r.step("simulate homing (sports hall, thesis Figs. 18–20, with ablations)"):
        study = StudyPlan(trials=plan.hall_trials, ablations=plan.homing_ablations, routes=plan.hall_routes,
                          route_length_m=plan.hall_route_length_m, before_trials=plan.before_trials)
        setups = run_study(study_dir, study, {"scene": hall["textons"], "room": room["textons"]}, jobs=2,
                           progress=info)
        df = load_study(study_dir)
        df.to_csv(study_dir / "study.csv", index=False, float_format="%.4g")
    r.sections["homing_study"] = (df, setups, study_dir)
    noise = ("--noise-deg-per-sqrt-s", plan.noise_deg_per_sqrt_s)
    with r.step("simulate homing (photo room)"):
        for kind in plan.routes:
            d = out / "homing" / f"photo-room-{kind}"
            _famcli("simulate", "homing", "photo-room", "--route", kind, "-o", d, "--memory", plan.memory,
                    "--representations", plan.homing_representations, "--trials", plan.trials,
                    "--rate", plan.homing_rate, *noise, "--textons", room["textons"], "--jobs", 2, "--seed", 0)
            r.homing_dirs.append((f"photo room, {kind} route", d))
    with r.step("simulate homing (recorded arena)"):
        d = out / "homing" / "recorded-arena-straight"
        first = plan.routes[0]
        _famcli("simulate", "homing", room["arena"], "--route", room[f"route:{first}"], "-o", d, "--memory",
                "perfect", "--representations", plan.homing_representations, "--trials", plan.trials,
                "--rate", plan.homing_rate, "--textons", room["textons"], *noise, "--seed", 0)
        r.homing_dirs.append((f"along the recorded arena (rendered → MP4 → extracted), {first} route from its bag", d))
    r.sections["homing"] = r.homing_dirs


def _real_imagery(r: _Run, data_dir: Path, textons: Path) -> None:
    """Rotation at the Poly Haven places, and in a panorama-room arena made from one of them."""
    plan, work, out = r.plan, r.work, r.out
    with r.step("real imagery: Poly Haven rotation"):
        panos = sorted(Path(data_dir).glob("**/*_1k.hdr"))
        if not panos:
            raise InputError(f"no Poly Haven panoramas (*_1k.hdr) under {data_dir}")
        ph = work / "polyhaven"
        _famcli("extract", "panorama", *panos, "-o", ph, "--size", "160x90", "--step", plan.polyhaven_step_deg)
        _famcli("analyze", "rotation", *THESIS_SMOOTHING, ph, "-o", out / "polyhaven-rotation", "--textons", textons, "--jobs", 2)
        r.sections["polyhaven"] = out / "polyhaven-rotation"
    with r.step("real imagery: panorama-room arena"):
        name = "empty_warehouse_01"
        pano = next((p for p in panos if p.name.startswith(name)), panos[0])
        prec, parena = work / "panorama-room", work / "panorama-arena"
        _famcli("datasets", "render", f"panorama-room:{pano}", "-o", prec, "--layout", "cyberzoo",
                "--grid", plan.grid, "--translation-grid", 3, "--routes", "none", "--size", plan.render_size, "--jobs", 2)
        _extract_rotation(prec, parena)
        _famcli("analyze", "rotation", *THESIS_SMOOTHING, parena, "-o", out / "panorama-room-rotation", "--textons", textons, "--jobs", 2)
        r.sections["panorama_room"] = out / "panorama-room-rotation"
        r.sections["panorama_room_name"] = name


def _prune_work(work: Path) -> int:
    """Delete the renders' frames, videos and bags under ``work`` (keeping run.json, tables, dictionaries); bytes freed."""
    freed = 0
    for path in sorted(work.rglob("*"), reverse=True):
        if path.is_file() and (path.parent.name == "frames" or path.suffix in (".mp4", ".db3", ".bag", ".mcap")):
            freed += path.stat().st_size
            path.unlink()
        elif path.is_dir() and not any(path.iterdir()):
            path.rmdir()
    return freed


def run(out: Path, quick: bool = False, data_dir: Path | None = None, keep_work: bool = False) -> Path:
    """Run the whole reproduction into ``out``; returns REPORT.md.

    Raises
    ------
    ParameterError
        ``out`` holds something this command did not make.
    InputError
        ``data_dir`` has no panoramas.
    FamcliError
        A step failed, or the results failed their checks.
    """
    from famcli.progress import logger

    out = Path(out)
    _start(out)
    expected = _ExpectedWarnings()
    logger.addFilter(expected)
    try:
        return _run(out, quick, data_dir, keep_work, expected)
    finally:
        logger.removeFilter(expected)


def _run(out: Path, quick: bool, data_dir: Path | None, keep_work: bool, expected: "_ExpectedWarnings") -> Path:
    r = _Run(out, QUICK if quick else FULL)
    room = _photo_room(r)
    r.sections["recording"] = room["recording"]
    _photo_room_sim(r)
    hall = _sports_hall(r)
    _homing(r, room, hall)
    if data_dir is not None:
        _real_imagery(r, data_dir, room["textons"])
    for src, dst in ((room["recording"] / "preview.png", "arena-preview.png"),
                     (hall["recording"] / "preview.png", "sports-hall-preview.png"),
                     (r.work / "textons.png", "textons.png"), (r.work / "textons-histogram.png", "textons-histogram.png")):
        if src.is_file():
            shutil.copyfile(src, out / dst)
    with r.step("measure representation speeds"):
        r.sections["rates"] = measure_rates(r.sections["homing_study"][2] / "thesis" / r.plan.hall_routes[0])
    r.sections["cpu_s"] = r.cpu
    r.sections["warning_counts"] = expected.counts
    report = write_report(out, r.plan, r.sections, r.timings, data_dir)
    problems = verify_results(out)
    (out / "checks.json").write_text(json.dumps({"problems": problems, "timings_s": r.timings, "cpu_s": r.cpu}, indent=2) + "\n")
    if problems:
        raise FamcliError("the reproduction's results failed their checks: " + "; ".join(problems))
    if not keep_work:
        freed = _prune_work(r.work)
        info(f"removed the intermediate renders ({freed / 1e6:,.0f} MB; --keep-work keeps them)")
    info(f"\nwrote {report} and {report.with_suffix('.html')} in {sum(r.timings.values()):.0f} s; all checks passed")
    return report


@click.command("reproduce", context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("results"), show_default=True,
              help="Results folder (replaced if an earlier reproduction made it).")
@click.option("--quick", is_flag=True, help="The reduced form CI runs (a few minutes).")
@click.option("--data", "data_dir", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="A folder holding the Poly Haven panoramas (adds the real-imagery tables).")
@click.option("--keep-work", is_flag=True, help="Keep the intermediate renders (frames, videos, bags) under OUT/work.")
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
def reproduce(out: Path, quick: bool, data_dir: Path | None, keep_work: bool, debug: bool) -> None:
    """The thesis's validation end to end, offline, on the embedded photo room (``make reproduce``)."""
    run(out, quick=quick, data_dir=data_dir, keep_work=keep_work)


def main(argv: list[str] | None = None) -> None:
    """``python -m famcli.reproduce``, with famcli's error contract (one ``Error:`` line, exit 1; 2 for a command-line mistake)."""
    from famcli.cli.main import main as famcli_main

    famcli_main(argv, command=reproduce, prog_name="python -m famcli.reproduce")


if __name__ == "__main__":
    main()
