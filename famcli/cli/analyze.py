"""``famcli analyze rotation | translation``: the thesis's rotation and translation evaluations (DESIGN §5)."""

from __future__ import annotations

import time
from pathlib import Path

import click

from famcli.cli.options import SPANS, jobs_option, model_options, output_option, overwrite_option, step_option
from famcli.errors import InputError

__all__ = ["analyze", "rotation", "translation"]


@click.group()
def analyze() -> None:
    """Evaluate familiarity: rotation on the spot (Table III, Figs. 6, 10, 11, 16) and translation (Figs. 13, 14, 17)."""


def _common(f):
    """The arguments and model options both analyses take."""
    f = overwrite_option(f)
    f = model_options()(f)
    f = output_option("Output folder (built atomically).")(f)
    return click.argument("dataset", type=click.Path())(f)


def _prepare(dataset_path, output, overwrite, names, memory, raw_size, edges_size, textons_path,
             patches_per_image, seed):
    from famcli.analysis import build_representations
    from famcli.atomic import check_output
    from famcli.dataset import Dataset
    from famcli.progress import info

    check_output(Path(output), overwrite)  # fail before any work
    if raw_size is None:
        raw_size = (16, 12) if memory == "infomax" else (64, 36)
    if edges_size is None:
        edges_size = (64, 36)
    if textons_path is not None and not Path(textons_path).is_file():
        raise InputError(f"--textons: dictionary not found: {textons_path}")
    ds = Dataset.read(dataset_path)
    reps, notes = build_representations(names, ds, raw_size=raw_size, edges_size=edges_size,
                                        textons=textons_path if "textons" in names else None,
                                        patches_per_image=patches_per_image, seed=seed)
    if "textons" in notes and textons_path is None:
        info(f"note: no --textons given: trained a texton dictionary on {len(notes['textons']['frames'])} frames "
             f"of {ds.root} (seed {seed})")
    return ds, names, reps, notes


def _memory_params(memory: str, seed: int, infomax_units: int, infomax_epochs: int, learning_rate: float) -> dict:
    if memory != "infomax":
        return {}
    return {"n_novelty": infomax_units, "epochs": infomax_epochs, "learning_rate": learning_rate, "random_state": seed}


@analyze.command()
@_common
@click.option("--trained-heading", type=float, default=180.0, show_default=True,
              help="Heading [deg] of the trained view (the binned frame nearest to it).")
@step_option()
@click.option("--smoothing-spans", type=SPANS, default="0,10,20,30,40,50,60,70,80,90", show_default=True,
              help="Moving-average spans [deg] for the smoothing sweep (Fig. 10).")
@click.option("--example-place", default=None, help="Place drawn in Figs. 6 and 11 (default: the first).")
@click.option("--strict", is_flag=True, help="Fail on a place that has to be skipped (gaps, < 360°).")
@jobs_option
def rotation(dataset, output, representations, memory, raw_size, edges_size, textons, patches_per_image,
             infomax_units, infomax_epochs, learning_rate, seed, overwrite, trained_heading, step_deg, smoothing_spans,
             example_place, strict, jobs):
    """Familiarity of every heading against the trained view, per place (thesis Table III, Fig. 16).

    DATASET holds rotation sequences: frames with a place and a heading_deg.
    """
    from famcli.analysis.rotation import check_step_deg, rotation_curves, rotation_metrics
    from famcli.atomic import atomic_dir
    from famcli.progress import info
    from famcli.provenance import write_run_json
    from famcli.report import write_rotation_report

    t0 = time.perf_counter()
    spans, step, textons_path = smoothing_spans, step_deg, textons
    memory_params = _memory_params(memory, seed, infomax_units, infomax_epochs, learning_rate)
    check_step_deg(step)  # before any texton training
    ds, names, reps, notes = _prepare(dataset, output, overwrite, representations, memory, raw_size, edges_size,
                                      textons_path, patches_per_image, seed)
    if example_place is not None and example_place not in ds.places():
        raise InputError(f"--example-place {example_place!r} is not a place of {ds.root} "
                         f"(places: {', '.join(ds.places()[:20]) or 'none'})")
    t_prep = time.perf_counter() - t0
    curves = rotation_curves(ds, reps, memory=memory, memory_params=memory_params,
                             trained_heading_deg=trained_heading, step_deg=step, strict=strict, n_jobs=jobs)
    for place, reason in curves.skipped.items():
        info(f"note: skipped place {place}: {reason}")
    metrics = rotation_metrics(curves, spans)
    t_metrics = time.perf_counter() - t0 - t_prep - curves.timings_s["curves"]
    with atomic_dir(output, overwrite=overwrite) as tmp:
        write_rotation_report(tmp, ds, curves, metrics, memory=memory, example_place=example_place,
                              extra_summary={"representation_params": {n: r.get_params() for n, r in reps.items()},
                                             "notes": notes})
        write_run_json(
            tmp,
            inputs={"dataset": ds.root, **({"textons": textons_path} if textons_path else {})},
            parameters={"representations": {n: r.get_params() for n, r in reps.items()}, "memory": memory,
                        "memory_params": memory_params, "trained_heading_deg": trained_heading,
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
def translation(dataset, output, representations, memory, raw_size, edges_size, textons, patches_per_image,
                infomax_units, infomax_epochs, learning_rate, seed, overwrite, heading, heading_tolerance, reference):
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
    textons_path = textons
    memory_params = _memory_params(memory, seed, infomax_units, infomax_epochs, learning_rate)
    ds, names, reps, notes = _prepare(dataset, output, overwrite, representations, memory, raw_size, edges_size,
                                      textons_path, patches_per_image, seed)
    t_prep = time.perf_counter() - t0
    result = translation_maps(ds, reps, heading_deg=heading, heading_tolerance_deg=heading_tolerance,
                              reference=reference, memory=memory, memory_params=memory_params)
    with atomic_dir(output, overwrite=overwrite) as tmp:
        write_translation_report(tmp, ds, result, memory=memory,
                                 extra_summary={"representation_params": {n: r.get_params() for n, r in reps.items()},
                                                "notes": notes})
        write_run_json(
            tmp,
            inputs={"dataset": ds.root, **({"textons": textons_path} if textons_path else {})},
            parameters={"representations": {n: r.get_params() for n, r in reps.items()}, "memory": memory,
                        "memory_params": memory_params, "heading_deg": heading,
                        "heading_tolerance_deg": heading_tolerance, "reference": reference, "seed": seed,
                        "patches_per_image": patches_per_image},
            timings_s={"prepare": t_prep, "maps": result.timings_s["maps"], "total": time.perf_counter() - t0},
            notes=notes,
        )
    info(f"{len(result.places)} places, reference {result.reference}; local optima "
         + ", ".join(f"{n} {result.n_optima(n)}" for n in names) + f" → {output}")
