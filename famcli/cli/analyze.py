"""``famcli analyze rotation | translation``: the thesis's rotation and translation evaluations (DESIGN §5)."""

from __future__ import annotations

import time
from pathlib import Path

import click

from famcli.cli.options import SIZE, jobs_option, overwrite_option
from famcli.errors import InputError

__all__ = ["analyze", "rotation", "translation"]

_REPS_HELP = "Comma-separated representations (raw, textons, hsv, edges)."


@click.group()
def analyze() -> None:
    """Evaluate familiarity: rotation on the spot (Table III, Figs. 6, 10, 11, 16) and translation (Figs. 13, 14, 17)."""


def _common(f):
    f = click.option("--seed", type=int, default=0, show_default=True,
                     help="Seed for texton training / patch sampling / Infomax weights.")(f)
    f = click.option("--memory", type=click.Choice(["perfect", "infomax"]), default="perfect", show_default=True,
                     help="Familiarity memory (perfect: −SSD, thesis eq. 1; infomax: eqs. 2–4).")(f)
    f = click.option("--patches-per-image", type=click.IntRange(1, None), default=None,
                     help="Textons: random patches per image (default: all patches).")(f)
    f = click.option("--textons", "textons_path", type=click.Path(dir_okay=False), default=None,
                     help="Texton dictionary (.npz from train-textons); default: train one on the dataset.")(f)
    f = click.option("--edges-size", type=SIZE, default=None, help="Edges: image size WxH (default 64x36).")(f)
    f = click.option("--raw-size", type=SIZE, default=None,
                     help="Raw pixels: image size WxH (default 64x36; Infomax: 16x12).")(f)
    f = click.option("--representations", default="raw,textons,hsv", show_default=True, help=_REPS_HELP)(f)
    f = click.option("-o", "--output", "output", required=True, type=click.Path(file_okay=False),
                     help="Output folder (built atomically).")(f)
    f = click.argument("dataset", type=click.Path())(f)
    return overwrite_option(f)


def _prepare(dataset_path, output, overwrite, representations, raw_size, edges_size, textons_path,
             patches_per_image, memory, seed):
    from famcli.analysis import build_models
    from famcli.atomic import check_output
    from famcli.cli.parsing import parse_representations
    from famcli.dataset import Dataset
    from famcli.progress import info

    check_output(Path(output), overwrite)  # fail before any work
    names = parse_representations(representations)
    if textons_path is not None and not Path(textons_path).is_file():
        raise InputError(f"--textons: dictionary not found: {textons_path}")
    ds = Dataset.read(dataset_path)
    models, notes = build_models(names, ds, memory=memory,
                                 representation_params={"raw": {"size": raw_size}, "edges": {"size": edges_size},
                                                        "textons": {"patches_per_image": patches_per_image}},
                                 textons=textons_path if "textons" in names else None, seed=seed)
    if notes.get("textons", {}).get("dictionary") == "fallback":
        info(f"note: no --textons given: trained a texton dictionary on {notes['textons']['images']} frames "
             f"of {ds.root} (seed {seed})")
    return ds, names, models, notes


def _rep_params(models) -> dict:
    return {n: m.representation.get_params() for n, m in models.items()}


@analyze.command()
@_common
@click.option("--trained-heading", type=float, default=180.0, show_default=True,
              help="Heading [deg] of the trained view (the binned frame nearest to it).")
@click.option("--step", type=float, default=5.0, show_default=True, help="Heading grid step [deg].")
@click.option("--smoothing-spans", default="0,10,20,30,40,50,60,70,80,90", show_default=True,
              help="Moving-average spans [deg] for the smoothing sweep (Fig. 10).")
@click.option("--example-place", default=None, help="Place drawn in Figs. 6 and 11 (default: the first).")
@click.option("--strict", is_flag=True, help="Fail on a place that has to be skipped (gaps, < 360°).")
@jobs_option
def rotation(dataset, output, overwrite, representations, raw_size, edges_size, textons_path, patches_per_image,
             memory, seed, trained_heading, step, smoothing_spans, example_place, strict, jobs):
    """Familiarity of every heading against the trained view, per place (thesis Table III, Fig. 16).

    DATASET holds rotation sequences: frames with a place and a heading_deg.
    """
    from famcli.analysis.rotation import check_step_deg, rotation_curves, rotation_metrics
    from famcli.cli.parsing import parse_spans
    from famcli.atomic import atomic_dir
    from famcli.progress import info
    from famcli.provenance import write_run_json
    from famcli.report import write_rotation_report

    t0 = time.perf_counter()
    spans = parse_spans(smoothing_spans)
    check_step_deg(step)  # before any texton training
    ds, names, models, notes = _prepare(dataset, output, overwrite, representations, raw_size, edges_size,
                                        textons_path, patches_per_image, memory, seed)
    if example_place is not None and example_place not in ds.places():
        raise InputError(f"--example-place {example_place!r} is not a place of {ds.root} "
                         f"(places: {', '.join(ds.places()[:20]) or 'none'})")
    t_prep = time.perf_counter() - t0
    curves = rotation_curves(ds, models, trained_heading_deg=trained_heading, step_deg=step, strict=strict,
                             n_jobs=jobs)
    for place, reason in curves.skipped.items():
        info(f"note: skipped place {place}: {reason}")
    metrics = rotation_metrics(curves, spans)
    t_metrics = time.perf_counter() - t0 - t_prep - curves.timings_s["curves"]
    with atomic_dir(output, overwrite=overwrite) as tmp:
        write_rotation_report(tmp, ds, curves, metrics, memory=memory, example_place=example_place,
                              extra_summary={"representation_params": _rep_params(models), "notes": notes})
        write_run_json(
            tmp,
            inputs={"dataset": ds.root, **({"textons": textons_path} if textons_path else {})},
            parameters={"representations": _rep_params(models), "memory": memory,
                        "models": {n: m.get_params() for n, m in models.items()}, "trained_heading_deg": trained_heading,
                        "step_deg": step, "smoothing_spans_deg": spans, "strict": strict, "jobs": jobs, "seed": seed,
                        "patches_per_image": patches_per_image, "example_place": example_place},
            timings_s={"prepare": t_prep, "curves": curves.timings_s["curves"], "metrics": t_metrics,
                       "total": time.perf_counter() - t0},
            notes=notes,
            places_skipped=curves.skipped,
        )
    t = metrics["table"]
    info(f"{len(curves.places)} places analysed, {len(curves.skipped)} skipped; BoA "
         + ", ".join(f"{n} {t[n]['boa_mean_pct']:.1f}%" for n in names) + f" → {output}")


@analyze.command()
@_common
@click.option("--heading", type=float, default=None,
              help="Heading [deg] of the views (default: the dataset's single heading).")
@click.option("--heading-tolerance", type=float, default=10.0, show_default=True,
              help="Largest difference [deg] between a view's heading and --heading.")
@click.option("--reference", default=None, help="Place of the reference view (default: the centre place).")
def translation(dataset, output, overwrite, representations, raw_size, edges_size, textons_path, patches_per_image,
                memory, seed, heading, heading_tolerance, reference):
    """Familiarity of views at one heading over a grid (or scattered places) against a reference view.

    Writes a familiarity map per representation with steepest-ascent arrows and
    the number of local optima (thesis Table II, Figs. 13, 14, 17).
    """
    from famcli.analysis.translation import translation_maps
    from famcli.atomic import atomic_dir
    from famcli.progress import info
    from famcli.provenance import write_run_json
    from famcli.report import write_translation_report

    t0 = time.perf_counter()
    ds, names, models, notes = _prepare(dataset, output, overwrite, representations, raw_size, edges_size,
                                        textons_path, patches_per_image, memory, seed)
    t_prep = time.perf_counter() - t0
    result = translation_maps(ds, models, heading_deg=heading, heading_tolerance_deg=heading_tolerance,
                              reference=reference)
    with atomic_dir(output, overwrite=overwrite) as tmp:
        write_translation_report(tmp, ds, result, memory=memory,
                                 extra_summary={"representation_params": _rep_params(models), "notes": notes})
        write_run_json(
            tmp,
            inputs={"dataset": ds.root, **({"textons": textons_path} if textons_path else {})},
            parameters={"representations": _rep_params(models), "memory": memory,
                        "models": {n: m.get_params() for n, m in models.items()}, "heading_deg": heading,
                        "heading_tolerance_deg": heading_tolerance, "reference": reference, "seed": seed,
                        "patches_per_image": patches_per_image},
            timings_s={"prepare": t_prep, "maps": result.timings_s["maps"], "total": time.perf_counter() - t0},
            notes=notes,
        )
    info(f"{len(result.places)} places, reference {result.reference}; local optima "
         + ", ".join(f"{n} {result.n_optima(n)}" for n in names) + f" → {output}")
