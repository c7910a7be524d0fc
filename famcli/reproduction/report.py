"""REPORT.md's text: the thesis's tables beside famcli's, setup notes, the homing section, the tallies.

:func:`write_report` assembles REPORT.md (and, through :mod:`famcli.reproduction.html`, REPORT.html) from
what :mod:`famcli.reproduce` ran; every number is read from the commands' output files.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
import numpy as np

from famcli.analysis.rotation import THESIS_TABLE_III
from famcli.report.tables import markdown_table
from famcli.reproduction.html import write_html

__all__ = ["THESIS_TABLES", "EXPECTED_WARNINGS", "FIGURE_CAPTIONS", "write_report", "measure_rates"]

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
        df, setups, study_dir = study.table, study.setups, study.folder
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


def _tally_numbers(text: str) -> tuple[int, int]:
    """(agree, total) over every comparison table row of a report's text."""
    rows = re.findall(r"^\|[^|\n]+\|[^|\n]+\|[^|\n]+\| (yes|no) \|$", text, flags=re.M)
    return sum(r == "yes" for r in rows), len(rows)


def _intro(out: Path, sections: dict) -> list[str]:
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


def write_report(out: Path, sections: dict, timings: dict[str, float], data_dir: Path | None) -> Path:
    """Assemble REPORT.md (and REPORT.html with the figures inline)."""
    body = (_simulation_sections(out, sections) + _real_imagery_sections(out, sections, data_dir)
            + _homing_rates_and_time_sections(out, sections, timings))
    body_text = "\n".join(body)
    head, claims = _report_head(out, sections, timings, body_text)
    report = out / "REPORT.md"
    report.write_text("\n".join(head) + "\n" + body_text + "\n")
    (out / "conclusions.json").write_text(json.dumps(
        [{"section": c.section, "claim": c.claim, "evidence": c.evidence, "verdict": c.verdict.value} for c in claims],
        indent=2, ensure_ascii=False) + "\n")
    write_html(report)
    return report




def _simulation_sections(out: Path, sections: dict) -> list[str]:
    """Rotation in the Cyberzoo layout and the simulated scenes, and translation (Tables III, I, II)."""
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
    body += ["## Translation (thesis Table II, Figs. 13, 14, 17)", "", _table_ii_block(out, ablations)]
    for folder, scene, label in ((out / "sports-hall" / "translation", "hall", "sports hall"),
                                 (out / "photo-room-48x32" / "translation", "room", "photo room"),
                                 (trans, "cyberzoo", "photo room, Cyberzoo layout")):
        for fig in _figures(folder):
            body.append(_figure_md(out, fig, f"{label} — " + _scene_caption(scene, fig)))
    if "memories" in sections:
        from famcli.reproduction.memories_study import memories_section

        study = sections.get("homing_study")
        body += memories_section(sections["memories"], sections.get("memories_homing"),
                                 study.trials if study is not None else None)
    return body


def _real_imagery_sections(out: Path, sections: dict, data_dir: Path | None) -> list[str]:
    """The Poly Haven places and the panorama-room arena, when the run had real imagery."""
    body: list[str] = []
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
    return body


def _homing_rates_and_time_sections(out: Path, sections: dict, timings: dict[str, float]) -> list[str]:
    """Homing, the control-loop step rates, the wall time and the warnings the design expects."""
    body: list[str] = []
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
    return body


def _report_head(out: Path, sections: dict, timings: dict[str, float], body_text: str) -> tuple[list[str], list]:
    """The tallies, the homing headline, the claim-by-claim table and the figures before the body; and the claims."""
    from famcli.reproduction.conclusions import claims_table, evaluate_claims, load_evidence, tally, Verdict
    from famcli.reproduction.homing_study import homing_headline

    homing = sections.get("homing_study")
    evidence = load_evidence(out, {"hall": sections.get("smoothing_readings", {}).get("matlab", {})},
                             homing.table if homing else None, homing.trials if homing else None)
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
        head += ["**Homing** (sports hall, the thesis's setup; section Homing): " + homing_headline(homing.table, homing.setups),
                 ""]
    head += [f"Run time {sum(timings.values()):.0f} s on this machine; the steps are timed at the end.", ""]
    head += _intro(out, sections) + [""]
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
    return head, claims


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


def _table_ii_block(out: Path, ablations: dict) -> str:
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
