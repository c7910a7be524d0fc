"""famcli.report: the tables, CSV files, summaries and figures an evaluation writes (docs/architecture.md §5).

:func:`write_rotation_report` and :func:`write_translation_report` fill an output
folder (built atomically by the caller) from the results of
:mod:`famcli.analysis.rotation` and :mod:`famcli.analysis.translation`.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from famcli.infra.provenance import jsonable

__all__ = ["write_rotation_report", "span_axis_label", "read_rotation_curves", "write_smoothing_readings",
           "OVER_SMOOTHED_SPAN", "write_translation_report", "ROTATION_FIGURES", "TRANSLATION_FIGURES",
           "smoothed_peak_offsets_deg"]

ROTATION_FIGURES = ("fig16-mean-curves.png", "fig06-single-place.png", "fig10-boa-vs-smoothing.png",
                    "fig11-smoothed-curves.png")
TRANSLATION_FIGURES = ("fig17-familiarity-maps.png",)


def _write_json(path: Path, data: Mapping) -> None:
    path.write_text(json.dumps(jsonable(data, nan_as_none=True), indent=2, allow_nan=False) + "\n")


#: The thesis's over-smoothed span (Fig. 11: "over smoothing (smoothing span of 70)").
OVER_SMOOTHED_SPAN = 70.0


def _fig11_spans(spans: Sequence[float], mean_boa: Mapping[str, float]) -> list[float]:
    """No smoothing, the span of the best mean BoA, and an over-smoothed span (the thesis: 0, 30, 70).

    The over-smoothed span is 70 when the sweep has it and it is not the best, else the widest span.
    """
    def score(span: float) -> float:
        v = mean_boa.get(f"{span:g}", float("nan"))
        return v if math.isfinite(v) else -1.0

    best = max(spans, key=lambda span: (score(span), -span))  # the smaller span on ties
    over = OVER_SMOOTHED_SPAN if OVER_SMOOTHED_SPAN in spans and OVER_SMOOTHED_SPAN != best else max(spans)
    chosen = [0.0, float(best), float(over)]
    return list(dict.fromkeys(chosen))


def read_rotation_curves(folder: os.PathLike | str):
    """The unsmoothed curves a rotation analysis wrote (``curves.csv``, span 0) as a RotationCurves."""
    from famcli.analysis.rotation import PlaceCurves, RotationCurves

    c = pd.read_csv(Path(folder) / "curves.csv")
    span_col = next(col for col in c.columns if col.startswith("smoothing_span_"))
    c = c[c[span_col] == 0]
    reps = list(dict.fromkeys(c["representation"]))
    headings = np.sort(c["heading_deg"].unique())
    places = []
    for place, sub in c.groupby("place", sort=False):
        curves = {}
        for rep, one in sub.groupby("representation", sort=False):
            one = one.sort_values("heading_deg")
            curves[rep] = one["familiarity"].to_numpy(dtype=float)
            trained = int(np.flatnonzero(one["trained"].to_numpy())[0])
        places.append(PlaceCurves(str(place), np.arange(headings.size), trained, curves))
    step = float(headings[1] - headings[0])
    return RotationCurves(headings, step, float(headings[places[0].trained_bin]), reps, places, {})


def write_smoothing_readings(folder: os.PathLike | str, path: os.PathLike | str,
                             spans: Sequence[float] = (0, 10, 20, 30, 40, 50, 60, 70, 80, 90)) -> dict[str, dict]:
    """Fig. 10 under both readings from a rotation analysis's own curves.csv: one panel per reading.

    Returns ``{method: {rep: {span: mean BoA %}}}`` (spans as ``f"{s:g}"``).
    """
    from famcli.analysis.rotation import SMOOTHING_METHODS, rotation_metrics
    from famcli.report.figures import plot_boa_vs_smoothing_readings, save_figure

    curves = read_rotation_curves(folder)
    out = {method: rotation_metrics(curves, spans, smoothing=method)["smoothing"] for method in SMOOTHING_METHODS}
    save_figure(plot_boa_vs_smoothing_readings(
        spans, {span_axis_label(m, curves.step_deg): {r: [out[m][r][f"{s:g}"] for s in spans]
                                                      for r in curves.representations} for m in out}), path)
    return out


def smoothed_peak_offsets_deg(folder: os.PathLike | str, spans: Sequence[float], method: str = "matlab") -> dict:
    """Median |heading of a smoothed curve's maximum − trained heading| over places, per representation and span.

    Smoothing moves a curve's peak where the curve is lopsided about the trained heading; a BoA measured
    on a curve whose peak has left the trained heading describes another heading. Reads the unsmoothed
    curves a rotation analysis wrote (``curves.csv``). Returns ``{rep: {f"{span:g}": degrees}}``.
    """
    from famcli.analysis.rotation import smooth_curves

    curves = read_rotation_curves(folder)
    trained = np.array([p.trained_bin for p in curves.places])
    out: dict[str, dict[str, float]] = {}
    for rep in curves.representations:
        y = curves.curve_array(rep)
        out[rep] = {}
        for span in spans:
            sm = smooth_curves(y, span, curves.step_deg, method) if span else y
            off = (np.argmax(sm, axis=1) - trained) * curves.step_deg
            out[rep][f"{span:g}"] = float(np.median(np.abs((off + 180.0) % 360.0 - 180.0)))
    return out


_UNIT_WORDS = {"deg": "°", "samples": " samples"}


def _smoothing_words(method: str, step_deg: float) -> str:
    if method == "matlab":
        return (f"MATLAB smooth(y, span) on the 0…360° array (not circular), span in samples of {step_deg:g}°, "
                "an even span reduced by 1")
    return "circular moving average, span in degrees"


def span_axis_label(method: str, step_deg: float) -> str:
    """Axis label of a smoothing span under ``method`` (its unit named)."""
    if method == "matlab":
        return f"smoothing span [samples of {step_deg:g}°] (MATLAB smooth)"
    return "smoothing span [deg] (circular moving average)"


def _tie_notes(metrics: Mapping[str, Any]) -> list[str]:
    t = metrics["tie_tolerance"]
    return [f"tie tolerance {t:g}: a rise below {t:g} × the curve's range does not end a basin"] if t else []


def _rotation_notes(curves, metrics: Mapping[str, Any], memory: str, thesis: Sequence[str]) -> list[str]:
    """The lines under the rotation table: what was analysed, and the thesis's Table III beside it."""
    from famcli.analysis.rotation import THESIS_TABLE_III

    reps = curves.representations
    notes = [
        f"{metrics['table'][reps[0]]['n_places']} places, memory {memory}, trained view nearest "
        f"{curves.trained_heading_deg:g}°, headings every {curves.step_deg:g}°",
        "std. dev. is the sample standard deviation (n − 1), as MATLAB's std",
    ] + _tie_notes(metrics)
    if curves.skipped:
        notes.append(f"{len(curves.skipped)} place(s) skipped (reasons in summary.json)")
    if thesis:
        notes.append("thesis Table III (Cyberzoo): " + "; ".join(
            f"{r}: BoA {THESIS_TABLE_III[r]['boa_mean_pct']} ± {THESIS_TABLE_III[r]['boa_std_pct']} %, "
            f"peak ratio {THESIS_TABLE_III[r]['peak_ratio_mean']}, correlation {THESIS_TABLE_III[r]['correlation_mean']}"
            for r in thesis))
    return notes


def _write_curves_csv(path: Path, dataset, curves, metrics: Mapping[str, Any]) -> Path:
    """curves.csv: long format, one row per place × representation × span × heading (span column with its unit)."""
    from famcli.analysis.rotation import smooth_curves

    method, unit = metrics["smoothing_method"], metrics["span_unit"]
    files = dataset.frames["file"].to_numpy()
    spans = [0.0] + [s for s in metrics["spans"] if s != 0]
    parts = []
    n = len(curves.headings_deg)
    for rep in curves.representations:
        F = curves.curve_array(rep)
        for span in spans:
            S = F if span == 0 else smooth_curves(F, span, curves.step_deg, method)
            for i, pc in enumerate(curves.places):
                parts.append(pd.DataFrame({
                    "place": pc.place, "representation": rep, "smoothing": method, f"smoothing_span_{unit}": span,
                    "heading_deg": curves.headings_deg, "file": files[pc.frames], "familiarity": S[i],
                    "trained": np.arange(n) == pc.trained_bin,
                }))
    pd.concat(parts, ignore_index=True).to_csv(path, index=False, float_format="%.9g")
    return path


def _rotation_figures(folder: Path, curves, metrics: Mapping[str, Any], example_place: str | None,
                      figure_format: str = "png", dpi: float | None = None) -> dict[str, Path]:
    """Figs. 16, 6, 10 and 11 of a rotation analysis (6 and 11 for ``example_place``, default the first)."""
    from famcli.analysis.rotation import smooth_curves
    from famcli.report import figures

    reps = curves.representations
    method, unit = metrics["smoothing_method"], metrics["span_unit"]
    out = {}

    def save(name: str, fig) -> None:
        name = figures.figure_name(name, figure_format)
        out[name] = figures.save_figure(fig, folder / name, dpi=dpi, figure_format=figure_format)

    curve_arrays = {r: curves.curve_array(r) for r in reps}
    save("fig16-mean-curves.png", figures.plot_mean_curves(curves.headings_deg, curve_arrays,
                                                           trained_heading_deg=curves.trained_heading_deg))
    names = [p.place for p in curves.places]
    k = names.index(example_place) if example_place in names else 0
    place = names[k]
    per_place = metrics["per_place"]
    bounds = {r: (per_place[r][place]["boa_left_deg"], per_place[r][place]["boa_right_deg"],
                  per_place[r][place]["boa_pct"]) for r in reps}
    save("fig06-single-place.png", figures.plot_single_place(curves.headings_deg, {r: curve_arrays[r][k] for r in reps},
                                                             bounds, place))
    sp = metrics["spans"]
    save("fig10-boa-vs-smoothing.png", figures.plot_boa_vs_smoothing(
        sp, {r: [metrics["smoothing"][r][f"{s:g}"] for s in sp] for r in reps},
        span_label=span_axis_label(method, curves.step_deg)))
    smoothed = {}
    for r in reps:
        chosen = _fig11_spans(sp, metrics["smoothing"][r])
        smoothed[r] = {s: (curve_arrays[r][k] if s == 0 else smooth_curves(curve_arrays[r][k], s, curves.step_deg, method))
                       for s in chosen}
    save("fig11-smoothed-curves.png", figures.plot_smoothed_curves(curves.headings_deg, smoothed, place,
                                                                   span_unit=_UNIT_WORDS[unit]))
    return out


def write_rotation_report(folder: os.PathLike | str, dataset, curves, metrics: Mapping[str, Any],
                          memory: str = "perfect", example_place: str | None = None,
                          extra_summary: Mapping[str, Any] | None = None, figure_format: str = "png",
                          dpi: float | None = None) -> dict[str, Path]:
    """Write table.csv/.md, smoothing.csv/.md, curves.csv, places.csv, summary.json and the four figures of a rotation analysis.

    Parameters
    ----------
    folder : path
        An existing (temporary) output folder.
    dataset : famcli.dataset.Dataset
        For the frame file names in curves.csv.
    curves : famcli.analysis.rotation.RotationCurves
    metrics : dict from :func:`famcli.analysis.rotation.rotation_metrics`
    example_place : str, optional
        The place drawn in Figs. 6 and 11 (default: the first analysed place).
    figure_format : {"png", "svg", "pdf"}
        The figures' file format (their names end in it).
    dpi : float, optional
        Resolution of the figures (default :data:`famcli.report.figures.DPI`).
    """
    from famcli.analysis.rotation import THESIS_TABLE_III
    from famcli.report.tables import rotation_table_rows, smoothing_table, write_table_csv, write_table_md

    folder = Path(folder)
    reps = curves.representations
    header = ["metric"] + reps
    rows = rotation_table_rows(metrics["table"], reps)
    thesis = [r for r in reps if r in THESIS_TABLE_III]
    out = {"table.csv": write_table_csv(folder / "table.csv", header, rows)}
    out["table.md"] = write_table_md(folder / "table.md", "Rotation: familiarity performance metrics", header, rows,
                                     _rotation_notes(curves, metrics, memory, thesis))
    s_header, s_rows = smoothing_table(metrics, reps, curves.step_deg)
    out["smoothing.csv"] = write_table_csv(folder / "smoothing.csv", s_header, s_rows)
    out["smoothing.md"] = write_table_md(
        folder / "smoothing.md", "Rotation: BoA against smoothing span (Fig. 10)", s_header, s_rows,
        [f"smoothing: {_smoothing_words(metrics['smoothing_method'], curves.step_deg)}; span 0 is no smoothing",
         "peak offset: |heading of the smoothed curve's peak the BoA climbs to − trained heading|; a displaced "
         "peak means the BoA is credited to a basin whose optimum is not the trained view",
         "std. dev. is the sample standard deviation (n − 1)"] + _tie_notes(metrics))
    out["curves.csv"] = _write_curves_csv(folder / "curves.csv", dataset, curves, metrics)
    metrics_frame = getattr(metrics, "to_frame", None)
    if metrics_frame is not None:  # a RotationMetrics (a plain dict carries no per-place table)
        metrics_frame().to_csv(folder / "places.csv", index=False, float_format="%.9g")
        out["places.csv"] = folder / "places.csv"
    summary = {
        "analysis": "rotation",
        "dataset": str(dataset.root),
        "memory": memory,
        "representations": reps,
        "step_deg": curves.step_deg,
        "trained_heading_deg": curves.trained_heading_deg,
        "places_analysed": [p.place for p in curves.places],
        "places_skipped": curves.skipped,
        "table": metrics["table"],
        "per_place": metrics["per_place"],
        "smoothing": metrics["smoothing_method"],
        "tie_tolerance": metrics["tie_tolerance"],
        f"smoothing_spans_{metrics['span_unit']}": metrics["spans"],
        f"boa_mean_pct_by_span_{metrics['span_unit']}": metrics["smoothing"],
        f"boa_std_pct_by_span_{metrics['span_unit']}": metrics["smoothing_std"],
        f"peak_offset_mean_deg_by_span_{metrics['span_unit']}": metrics["peak_offset"],
        f"peak_offset_std_deg_by_span_{metrics['span_unit']}": metrics["peak_offset_std"],
        "thesis_table_iii_cyberzoo": {r: THESIS_TABLE_III[r] for r in thesis},
    }
    summary.update(extra_summary or {})
    _write_json(folder / "summary.json", summary)
    out["summary.json"] = folder / "summary.json"
    out.update(_rotation_figures(folder, curves, metrics, example_place, figure_format, dpi))
    return out


def write_translation_report(folder: os.PathLike | str, dataset, result, memory: str = "perfect",
                             extra_summary: Mapping[str, Any] | None = None, figure_format: str = "png",
                             dpi: float | None = None) -> dict[str, Path]:
    """Write map.csv, table.csv/.md, summary.json and the familiarity-map figure of a translation analysis.

    ``result`` is a :class:`famcli.analysis.translation.TranslationResult`; ``figure_format`` and
    ``dpi`` as :func:`write_rotation_report`'s.
    """
    from famcli.analysis.rotation import THESIS_TABLE_III
    from famcli.report import figures
    from famcli.report.tables import translation_table_rows, write_table_csv, write_table_md

    folder = Path(folder)
    reps = list(result.familiarity)
    n_opt = {r: result.n_optima(r) for r in reps}
    header = ["metric"] + reps
    rows = translation_table_rows(n_opt, reps)
    out = {"table.csv": write_table_csv(folder / "table.csv", header, rows)}
    layout = "grid" if result.layout.is_grid else "scattered (Delaunay neighbours)"
    notes = [f"{len(result.places)} places ({layout}), heading {result.heading_deg:g}°, reference place "
             f"{result.reference}, memory {memory}",
             "local optima: strict maxima over the 8-neighbourhood (grid) or Delaunay neighbours; the global maximum counts"]
    thesis = [r for r in reps if r in THESIS_TABLE_III]
    if thesis:
        notes.append("thesis Table III (Cyberzoo): " + ", ".join(f"{r} {THESIS_TABLE_III[r]['local_optima']}" for r in thesis))
    out["table.md"] = write_table_md(folder / "table.md", "Translation: familiarity performance metrics", header, rows, notes)
    result.to_frame(dataset).to_csv(folder / "map.csv", index=False, float_format="%.9g")
    out["map.csv"] = folder / "map.csv"
    summary = {
        "analysis": "translation",
        "dataset": str(dataset.root),
        "memory": memory,
        "representations": reps,
        "heading_deg": result.heading_deg,
        "reference": result.reference,
        "layout": {"grid": result.layout.is_grid,
                   "nx": int(len(result.layout.xs_m)) if result.layout.is_grid else None,
                   "ny": int(len(result.layout.ys_m)) if result.layout.is_grid else None,
                   "spacing_m": list(result.layout.spacing_m) if result.layout.spacing_m else None},
        "places": len(result.places),
        "local_optima": n_opt,
        "local_optima_places": {r: [p for p, o in zip(result.places, result.optima[r]) if o] for r in reps},
        "global_maximum_place": {r: result.places[int(np.nanargmax(result.familiarity[r]))] for r in reps},
        "thesis_table_iii_cyberzoo": {r: {"local_optima": THESIS_TABLE_III[r]["local_optima"]} for r in thesis},
    }
    summary.update(extra_summary or {})
    _write_json(folder / "summary.json", summary)
    out["summary.json"] = folder / "summary.json"
    name = figures.figure_name("fig17-familiarity-maps.png", figure_format)
    out[name] = figures.save_figure(figures.plot_familiarity_maps(result), folder / name, dpi=dpi,
                                    figure_format=figure_format)
    return out
