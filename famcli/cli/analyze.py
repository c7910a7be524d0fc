"""``famcli analyze rotation | translation``: the thesis's rotation and translation evaluations (docs/architecture.md §5)."""

from __future__ import annotations

import time
from pathlib import Path

import click

from famcli.cli.options import (BYTE_SIZE, SPEEDS, InputPath, dask_options, figure_options, infomax_memory_params, jobs_option, json_option,
                                memory_params_for, model_options, output_option, overwrite_option, smoothing_option, smoothing_spans_option,
                                step_option, tie_tolerance_option, top_k_option)
from famcli.infra.errors import InputError

__all__ = ["analyze", "rotation", "translation", "route"]


@click.group()
def analyze() -> None:
    """Evaluate familiarity: rotation on the spot (Table III, Figs. 6, 10, 11, 16) and translation (Figs. 13, 14, 17)."""


_JSON = json_option


def _stdout_first(as_json: bool) -> None:
    """``--json`` prints the table on stdout: a closed one is refused before any work, not after the whole run."""
    if as_json:
        from famcli.cli.output import check_stdout

        check_stdout()


def _echo_table(output) -> None:
    """``--json``: the table the run wrote (OUTDIR/table.csv), as JSON records on stdout."""
    import pandas as pd

    from famcli.cli.output import echo_table_json

    echo_table_json(pd.read_csv(Path(output) / "table.csv", keep_default_na=False, na_values=[""]), written=output)


def _common(f):
    """The arguments and model options both analyses take."""
    f = _JSON(f)
    f = overwrite_option(f)
    f = figure_options()(f)
    f = model_options(crop=None)(f)
    f = output_option("Output folder (built atomically).")(f)
    return click.argument("dataset", type=InputPath())(f)


def _memory_params(memory: str, infomax_units: int, infomax_epochs: int, learning_rate: float, infomax_init: str,
                   infomax_standardise: bool, mb_params: dict) -> dict:
    infomax = infomax_memory_params(infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise)
    return memory_params_for(memory, infomax, mb_params)


def _prepare(dataset_path, output, overwrite, names, raw_size, edges_size, normalise, textons_path,
             patches_per_image, memory, memory_params, crop, seed, check_dataset=None):
    """Read the dataset and build the models (famcli.model); ``check_dataset(ds)`` runs in between.

    Anything that can be refused from the options and the dataset alone is
    refused before a texton dictionary is trained or a frame is encoded.
    """
    from famcli.infra.atomic import check_output
    from famcli.dataset import Dataset
    check_output(Path(output), overwrite, inputs=[dataset_path, textons_path])  # fail before any work
    if textons_path is not None and not Path(textons_path).is_file():
        raise InputError(f"--textons: dictionary not found: {textons_path}")
    ds = Dataset.read(dataset_path)
    if check_dataset is not None:
        check_dataset(ds)
    models, notes = _models(names, ds, raw_size, edges_size, normalise, textons_path, patches_per_image, memory,
                            memory_params, crop, seed)
    return ds, names, models, notes


def _models(names, ds, raw_size, edges_size, normalise, textons_path, patches_per_image, memory, memory_params, crop,
            seed):
    """One model per representation through famcli.model (the fallback dictionary learned on ``ds``)."""
    from famcli.analysis import build_models
    from famcli.model import check_normalise_applies
    from famcli.infra.progress import info

    check_normalise_applies(names, normalise)

    models, notes = build_models(names, ds, memory=memory,
                                 representation_params={"raw": {"size": raw_size, "normalise": normalise},
                                                        "edges": {"size": edges_size, "normalise": normalise},
                                                        "textons": {"patches_per_image": patches_per_image}},
                                 memory_params=memory_params, crop=crop,
                                 textons=textons_path if "textons" in names else None, seed=seed)
    if notes.get("textons", {}).get("dictionary") == "fallback":
        info(f"note: no --textons given: trained a texton dictionary on {notes['textons']['images']} frames "
             f"of {ds.root} (seed {seed})")
    return models, notes


def _rep_params(models) -> dict:
    return {n: m.representation.get_params() for n, m in models.items()}


def _model_params(models) -> dict:
    return {n: m.get_params() for n, m in models.items()}


class _RotationChecks:
    """What analyze rotation's options and the dataset's headings can refuse, before any texton training.

    The spans are checked at once: with the step given, against it; the step left to be inferred, for what
    no step allows (a MATLAB span that is not whole, a span that is not a number), since the turn's width is
    not known yet. :meth:`check_dataset` infers the step (``step``) and checks the turns.
    """

    def __init__(self, step_deg, spans, smoothing, example_place, strict):
        self.step_deg, self.spans, self.smoothing = step_deg, spans, smoothing
        self.example_place, self.strict = example_place, strict
        self.step = step_deg
        if step_deg is None:
            self.check_spans(1.0, n_steps=2**31)
        else:
            self.check_spans(step_deg)

    def check_spans(self, step_deg, n_steps=None):
        from famcli.analysis.rotation import check_smoothing_span, check_step_deg
        from famcli.infra.errors import ParameterError

        n_steps = check_step_deg(step_deg) if n_steps is None else n_steps
        for span in self.spans:
            try:
                check_smoothing_span(span, n_steps, step_deg, self.smoothing)
            except ParameterError as exc:
                raise InputError(f"--smoothing-spans: {exc}") from None

    def check_dataset(self, ds):
        from famcli.analysis.rotation import check_turns, infer_step_deg
        from famcli.infra.errors import DatasetError
        from famcli.infra.progress import info

        if self.example_place is not None and self.example_place not in ds.places():
            raise InputError(f"--example-place {self.example_place!r} is not a place of {ds.root} "
                             f"(places: {', '.join(ds.places()[:20]) or 'none'})")
        if self.step is None:
            self.step = infer_step_deg(ds)
            if self.step != 5.0:
                info(f"note: analysing at --step {self.step:g}, inferred from the spacing of the frames in the turns "
                     f"of {ds.root}")
            self.check_spans(self.step)
        try:
            check_turns(ds, self.step, self.strict)
        except DatasetError as exc:
            fitting = infer_step_deg(ds)
            if self.step_deg is not None and fitting > self.step:  # a step finer than the frames: say which one fits
                raise DatasetError(f"{exc}; the frames of its turns fit --step {fitting:g} (or leave --step out)") from None
            raise


@analyze.command()
@_common
@click.option("--trained-heading", type=float, default=180.0, show_default=True,
              help="Heading [deg] of the trained view (the binned frame nearest to it).")
@step_option(default=None)
@smoothing_option
@smoothing_spans_option
@tie_tolerance_option
@click.option("--example-place", default=None, help="Place drawn in Figs. 6 and 11 (default: the first).")
@click.option("--strict", is_flag=True, help="Fail on a place that has to be skipped (gaps, < 360°).")
@jobs_option
def rotation(dataset, output, representations, memory, crop, raw_size, edges_size, normalise, textons,
             patches_per_image, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params, seed,
             figure_format, dpi, overwrite, trained_heading,
             step_deg, smoothing, smoothing_spans, tie_tolerance, example_place, strict, jobs, as_json):
    """Familiarity of every heading against the trained view, per place (thesis Table III, Fig. 16).

    DATASET holds rotation sequences: frames with a place and a heading_deg.
    """
    from famcli.analysis.rotation import rotation_curves, rotation_metrics
    from famcli.infra.atomic import atomic_dir
    from famcli.infra.progress import info
    from famcli.infra.provenance import write_run_json
    from famcli.report import write_rotation_report

    t0 = time.perf_counter()
    _stdout_first(as_json)
    spans, textons_path = smoothing_spans, textons
    memory_params = _memory_params(memory, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params)
    checks = _RotationChecks(step_deg, spans, smoothing, example_place, strict)

    ds, names, models, notes = _prepare(dataset, output, overwrite, representations, raw_size, edges_size,
                                        normalise, textons_path, patches_per_image, memory, memory_params, crop, seed,
                                        check_dataset=checks.check_dataset)
    step = checks.step
    t_prep = time.perf_counter() - t0
    curves = rotation_curves(ds, models, trained_heading_deg=trained_heading, step_deg=step, strict=strict,
                             n_jobs=jobs)
    for place, reason in curves.skipped.items():
        info(f"note: skipped place {place}: {reason}")
    metrics = rotation_metrics(curves, spans, smoothing=smoothing, tie_tolerance=tie_tolerance)
    t_metrics = time.perf_counter() - t0 - t_prep - curves.timings_s["curves"]
    with atomic_dir(output, overwrite=overwrite) as tmp:
        write_rotation_report(tmp, ds, curves, metrics, memory=memory, example_place=example_place,
                              figure_format=figure_format, dpi=dpi, extra_summary={"representation_params": _rep_params(models), "notes": notes})
        write_run_json(
            tmp,
            inputs={"dataset": ds.root, **({"textons": textons_path} if textons_path else {})},
            parameters={"representations": _rep_params(models), "memory": memory, "models": _model_params(models),
                        "trained_heading_deg": trained_heading,
                        "step_deg": step, "smoothing": smoothing,
                        f"smoothing_spans_{metrics['span_unit']}": spans, "tie_tolerance": tie_tolerance, "strict": strict, "jobs": jobs, "seed": seed,
                        "patches_per_image": patches_per_image, "example_place": example_place},
            timings_s={"prepare": t_prep, "curves": curves.timings_s["curves"], "metrics": t_metrics,
                       "total": time.perf_counter() - t0},
            notes=notes,
            places_skipped=curves.skipped,
        )
    t = metrics["table"]
    info(f"{len(curves.places)} places analysed, {len(curves.skipped)} skipped; BoA "
         + ", ".join(f"{n} {t[n]['boa_mean_pct']:.1f}%" for n in names) + f" → {output}")
    if as_json:
        _echo_table(output)


@analyze.command()
@_common
@click.option("--heading", type=float, default=None,
              help="Heading [deg] of the views (default: the dataset's single heading).")
@click.option("--heading-tolerance", type=float, default=10.0, show_default=True,
              help="Largest difference [deg] between a view's heading and --heading.")
@click.option("--reference", default=None, help="Place of the reference view (default: the centre place).")
def translation(dataset, output, representations, memory, crop, raw_size, edges_size, normalise, textons,
                patches_per_image, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params,
                seed, figure_format, dpi, overwrite, as_json, heading,
                heading_tolerance, reference):
    """Familiarity of views at one heading over a grid (or scattered places) against a reference view.

    Writes a familiarity map per representation with steepest-ascent arrows and
    the number of local optima (thesis Table II, Figs. 13, 14, 17).
    """
    from famcli.analysis.translation import translation_maps, translation_views
    from famcli.infra.atomic import atomic_dir
    from famcli.infra.progress import info
    from famcli.infra.provenance import write_run_json
    from famcli.report import write_translation_report

    t0 = time.perf_counter()
    _stdout_first(as_json)
    textons_path = textons
    memory_params = _memory_params(memory, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params)
    if not 0 <= heading_tolerance <= 180:
        raise InputError(f"--heading-tolerance must be in [0, 180] degrees, got {heading_tolerance:g}")
    # The views (places, heading) are chosen before any texton training or encoding, so a bad choice fails first.
    ds, names, models, notes = _prepare(dataset, output, overwrite, representations, raw_size, edges_size,
                                        normalise, textons_path, patches_per_image, memory, memory_params, crop, seed,
                                        check_dataset=lambda ds: translation_views(ds, heading, heading_tolerance))
    t_prep = time.perf_counter() - t0
    result = translation_maps(ds, models, heading_deg=heading, heading_tolerance_deg=heading_tolerance,
                              reference=reference)
    with atomic_dir(output, overwrite=overwrite) as tmp:
        write_translation_report(tmp, ds, result, memory=memory, figure_format=figure_format, dpi=dpi,
                                 extra_summary={"representation_params": _rep_params(models), "notes": notes})
        write_run_json(
            tmp,
            inputs={"dataset": ds.root, **({"textons": textons_path} if textons_path else {})},
            parameters={"representations": _rep_params(models), "memory": memory, "models": _model_params(models),
                        "heading_deg": heading,
                        "heading_tolerance_deg": heading_tolerance, "reference": reference, "seed": seed,
                        "patches_per_image": patches_per_image},
            timings_s={"prepare": t_prep, "maps": result.timings_s["maps"], "total": time.perf_counter() - t0},
            notes=notes,
        )
    info(f"{len(result.places)} places, reference {result.reference}; local optima "
         + ", ".join(f"{n} {result.n_optima(n)}" for n in names) + f" → {output}")
    if as_json:
        _echo_table(output)


# --------------------------------------------------------------------------- analyze route

def _check_route_options(reference, query, output, overwrite, textons_path, tolerance_m, tolerance_frames,
                         matrix_path, scheduler, cache_dir, metric, memory, names) -> dict:
    """What ``analyze route`` refuses before reading a frame; returns the matrix files to write, per representation."""
    from famcli.infra.atomic import check_output

    if metric == "mad" and memory != "perfect":
        raise InputError(f"--metric mad is a perfect memory's score; --memory {memory} has its own")
    if (tolerance_m is None) == (tolerance_frames is None):
        raise InputError("give one of --tolerance-m D (ground truth by pose) and --tolerance-frames N (by order)")
    if matrix_path is not None and scheduler:
        raise InputError("--matrix writes the score matrices on this machine; leave out --scheduler to write them")
    check_output(Path(output), overwrite, inputs=[reference, query, textons_path])
    matrices = {}
    if matrix_path is not None:
        if Path(matrix_path).suffix != ".npy":
            raise InputError(f"--matrix {matrix_path}: the file name must end in .npy (numpy adds it otherwise)")
        matrices = ({names[0]: Path(matrix_path)} if len(names) == 1 else
                    {n: Path(matrix_path).with_name(f"{Path(matrix_path).stem}-{n}.npy") for n in names})
        for target in matrices.values():
            check_output(target, overwrite, inputs=[reference, query, textons_path])
    for role, folder in (("REFERENCE", reference), ("QUERY", query)):
        if cache_dir is not None and Path(cache_dir).resolve().is_relative_to(Path(folder).resolve()):
            raise InputError(f"--cache {cache_dir} is inside {role} {folder}: the cache would write into an input")
    if textons_path is not None and not Path(textons_path).is_file():
        raise InputError(f"--textons: dictionary not found: {textons_path}")
    return matrices


@analyze.command()
@click.argument("reference", type=InputPath())
@click.argument("query", type=InputPath())
@output_option("Output folder (built atomically).")
@model_options(crop=None, textons_role="default: train one on REFERENCE")
@click.option("--tolerance-m", type=click.FloatRange(0, None), default=None,
              help="Ground truth by pose: a match is right within this horizontal distance [m].")
@click.option("--tolerance-frames", type=click.IntRange(0, None), default=None,
              help="Ground truth by order: query frame i is right at reference frames i ± N.")
@top_k_option(10, "recall@k for k = 1 … K (a stored view is a REFERENCE frame)")
@click.option("--sequence-length", type=click.IntRange(1, None), default=None,
              help="Also match sequences of L query frames, SeqSLAM-style (Milford & Wyeth 2012).")
@click.option("--speeds", type=SPEEDS, default="0.8,0.9,1,1.1,1.2", show_default=True,
              help="Sequence matching: relative speeds tried (reference frames per query frame).")
@click.option("--contrast-radius", type=click.IntRange(1, None), default=5, show_default=True,
              help="Sequence matching: half-width [reference frames] of SeqSLAM's local contrast normalisation.")
@click.option("--metric", type=click.Choice(["ssd", "mad"]), default="ssd", show_default=True,
              help="Perfect memory: familiarity is minus the sum of squared differences (the thesis's eq. 1) or minus "
                   "the mean absolute difference (SeqSLAM's sum of absolute differences, over the vector's length).")
@click.option("--memory-limit", "memory_limit", type=BYTE_SIZE, default=None, metavar="SIZE",
              help="Working memory to plan for (e.g. 2GB, 512MiB): queries are scored in blocks that fit "
                   "[default: half the memory available at the start].")
@click.option("--matrix", "matrix_path", type=click.Path(path_type=Path, dir_okay=False, readable=False), default=None,
              help="Also write every query frame's familiarity to every reference frame (FILE.npy, queries × "
                   "reference, float32, block by block as a memory map); with several representations, "
                   "FILE-<representation>.npy each.")
@dask_options
@click.option("--cache", "cache_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              envvar="FAMCLI_CACHE", show_envvar=True,
              help="Keep the encoded frames in DIR/vectors, keyed by each dataset's content and the encoding: a "
                   "second run with other memories, tolerances or sequences does not encode again [default: "
                   "$FAMCLI_CACHE; without either, nothing is kept].")
@click.option("--no-figures", "no_figures", is_flag=True, help="Write no figures (tables, matches and run.json only).")
@figure_options()
@overwrite_option
@_JSON
def route(reference, query, output, representations, memory, crop, raw_size, edges_size, normalise, textons,
          patches_per_image, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params, seed,
          tolerance_m, tolerance_frames, top_k, sequence_length, speeds, contrast_radius, metric, memory_limit,
          matrix_path,
          scheduler, dask_timeout, cache_dir, no_figures, figure_format, dpi, overwrite, as_json):
    """Does the memory of one traversal (REFERENCE) recognise where each frame of another (QUERY) is?

    \b
    For every query frame, its familiarity to every reference frame; reports
    recall@k, precision-recall of best matches (familiarity as confidence),
    and with --sequence-length the same after SeqSLAM sequence matching.
    Ground truth by pose (--tolerance-m) or by frame order (--tolerance-frames).

    \b
    Example:
      famcli analyze route summer winter -o recognition --tolerance-frames 2 --sequence-length 10
    """
    import contextlib

    from famcli.analysis.route import evaluate_route, route_truth
    from famcli.infra.atomic import atomic_dir, atomic_file
    from famcli.dataset import Dataset
    from famcli.infra.errors import ParameterError
    from famcli.infra.progress import info, is_quiet
    from famcli.infra.provenance import write_run_json
    from famcli.report.route_figures import write_route_report

    t0 = time.perf_counter()
    _stdout_first(as_json)
    names, textons_path = representations, textons
    matrices = _check_route_options(reference, query, output, overwrite, textons_path, tolerance_m, tolerance_frames,
                                    matrix_path, scheduler, cache_dir, metric, memory, names)
    ref_ds, query_ds = Dataset.read(reference), Dataset.read(query)
    for role, ds in (("REFERENCE", ref_ds), ("QUERY", query_ds)):
        if len(ds) == 0:
            raise InputError(f"{role} {ds.root} has no frames")
    try:
        truth = route_truth(ref_ds, query_ds, tolerance_m=tolerance_m, tolerance_frames=tolerance_frames)
    except ParameterError as exc:
        raise InputError(f"--tolerance-m: {exc}; use --tolerance-frames N") from None
    if tolerance_frames is not None and len(ref_ds) != len(query_ds):
        info(f"note: by order, query frame i matches reference frame i ± {tolerance_frames}, but REFERENCE has "
             f"{len(ref_ds)} frames and QUERY {len(query_ds)}")
    models, notes = _models(names, ref_ds, raw_size, edges_size, normalise, textons_path, patches_per_image, memory,
                            _memory_params(memory, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params), crop, seed)
    t_prep = time.perf_counter() - t0
    n_without = int((truth.counts() == 0).sum())
    if n_without == len(query_ds):
        raise InputError("no query frame has a reference frame within the tolerance: nothing to recognise "
                         "(check the tolerance, or that the traversals cover one route)")
    if n_without:
        info(f"note: {n_without} of {len(query_ds)} query frames have no reference frame within the tolerance; "
             "they are left out of recall@k")
    ground_truth = ({"by": "pose", "tolerance_m": tolerance_m} if tolerance_m is not None
                    else {"by": "order", "tolerance_frames": tolerance_frames})
    sequence = (None if sequence_length is None else
                {"length": sequence_length, "speeds": speeds, "contrast_radius": contrast_radius})
    with contextlib.ExitStack() as written, atomic_dir(output, overwrite=overwrite) as tmp:
        temps = {n: written.enter_context(atomic_file(p, overwrite=overwrite)) for n, p in matrices.items()}
        result = evaluate_route(ref_ds, query_ds, models, truth, top_k=top_k, sequence_length=sequence_length,
                                speeds=speeds, contrast_radius=contrast_radius, progress=not is_quiet(),
                                memory_limit_bytes=memory_limit, matrix_paths=temps or None,
                                scheduler=scheduler, dask_timeout=dask_timeout, thumbnails=not no_figures,
                                cache_dir=cache_dir, metric=metric)
        for role, names_cached in result.cached.items():
            if names_cached:
                info(f"{role}: encoded frames from the cache ({', '.join(names_cached)})")
        result.matrix_files = dict(matrices)  # their names once written: the temporary files are renamed to them
        t_report = time.perf_counter()
        write_route_report(tmp, result, ref_ds, query_ds, memory=memory, ground_truth=ground_truth, sequence=sequence,
                           figure_format=figure_format, dpi=dpi, figures=not no_figures,
                           extra_summary={"representation_params": _rep_params(models), "notes": notes})
        timings = {"prepare": t_prep, **result.timings_s, "report": time.perf_counter() - t_report}
        write_run_json(
            tmp,
            inputs={"reference": ref_ds.root, "query": query_ds.root,
                    **({"textons": textons_path} if textons_path else {})},
            parameters={"representations": _rep_params(models), "memory": memory, "models": _model_params(models),
                        "ground_truth": ground_truth, "top_k": top_k,
                        "sequence": sequence, "seed": seed, "patches_per_image": patches_per_image,
                        "metric": metric, "memory_limit_bytes": memory_limit, "block_rows": result.block_rows,
                        "matrix": {n: str(p) for n, p in matrices.items()} or None, "scheduler": scheduler,
                        "figures": not no_figures,
                        "cache": None if cache_dir is None else {"folder": str(cache_dir), "used": result.cached}},
            timings_s={**timings, "total": time.perf_counter() - t0},
            notes=notes,
        )
    _route_done(result, names, len(ref_ds), output)
    if as_json:
        _echo_table(output)


def _route_done(result, names, n_reference: int, output) -> None:
    """The line ``analyze route`` ends with: the queries, and each representation's recall@1."""
    from famcli.infra.progress import info

    parts = []
    for n in names:
        text = f"{n} {result.single[n].recall_at_k[0]:.2f}"
        if n in result.sequence:
            text += f" (sequences {result.sequence[n].recall_at_k[0]:.2f})"
        parts.append(text)
    info(f"{result.n_queries_with_truth} queries against {n_reference} reference frames; recall@1 "
         + ", ".join(parts) + f" → {output}")
