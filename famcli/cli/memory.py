"""``famcli build-memory`` and ``famcli score``: familiarity memories from datasets, and scores."""

from __future__ import annotations

import time
from pathlib import Path

import click

from famcli.cli.options import (InputPath, deprecated, every_option, json_option, model_options, output_option,
                                overwrite_option, textons_option, top_k_option)

__all__ = ["build_memory", "score"]


def _selection_options(fn):
    fn = every_option(fn)
    fn = click.option("--place", "places", multiple=True, metavar="P", help="Only frames of place P (repeatable).")(fn)
    fn = click.option("--sequence", "sequences", multiple=True, metavar="S",
                      help="Only frames of sequence S (repeatable).")(fn)
    return fn


def _spec(representation, memory, raw_size, edges_size, normalise, textons, patches_per_image, crop, infomax_units,
          infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params, seed):
    from famcli.infra.errors import InputError
    from famcli.model import ModelSpec

    if raw_size is not None and representation != "raw":
        raise InputError(f"--raw-size applies to --representation raw, not {representation}")
    if edges_size is not None and representation != "edges":
        raise InputError(f"--edges-size applies to --representation edges, not {representation}")
    if textons is not None and representation != "textons":
        raise InputError(f"--textons applies to --representation textons, not {representation}")
    if textons is None and representation == "textons":
        raise InputError("the textons representation needs a texton dictionary: pass --textons DICT.npz "
                         "(made by famcli train-textons)")
    from famcli.cli.options import infomax_memory_params, memory_params_for

    infomax = infomax_memory_params(infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise)
    params = memory_params_for(memory, infomax, mb_params)
    size = raw_size if representation == "raw" else edges_size
    return ModelSpec(representation, memory, representation_params={"size": size, "patches_per_image": patches_per_image},
                     memory_params=params, crop=crop, seed=seed, normalise=normalise)


def _size_alias(raw_size, edges_size, representation):
    """The deprecated ``--size`` stood for the raw or the edges size: give it to the one in use."""
    aliased = click.get_current_context().meta.get("famcli.aliased", {})
    if aliased.get("raw_size") == "--size" and representation == "edges" and edges_size is None:
        return None, raw_size
    return raw_size, edges_size


@click.command("build-memory")
@click.argument("dataset", type=InputPath())
@output_option("The memory file to write (MEMORY.npz).", folder=False)
@model_options(many=False, crop=None, textons_role="needed for --representation textons")
@_selection_options
@overwrite_option
@deprecated("--kind", "--memory", "memory", "build-memory")
@deprecated("--novelty", "--infomax-units", "infomax_units", "build-memory")
@deprecated("--epochs", "--infomax-epochs", "infomax_epochs", "build-memory")
@deprecated("--size", "--raw-size", "raw_size", "build-memory")
def build_memory(dataset, output, representation, memory, raw_size, edges_size, normalise, textons, patches_per_image,
                 crop, infomax_units, infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params, sequences, places,
                 every, seed, overwrite):
    """Encode the frames of DATASET and store them in a familiarity memory (MEMORY.npz).

    \b
    Examples:
      famcli build-memory route -o route-raw.npz --representation raw --raw-size 64x36
      famcli build-memory route -o route-im.npz --representation raw --memory infomax --crop centre-third
    """
    from famcli.infra.atomic import check_output
    from famcli.dataset import Dataset
    from famcli.frames import fit_dataset, select_frames
    from famcli.model import build_model, frame_size
    from famcli.infra.progress import info
    from famcli.infra.provenance import run_record

    t0 = time.perf_counter()
    check_output(output, overwrite, inputs=[dataset, textons])
    kind = memory
    raw_size, edges_size = _size_alias(raw_size, edges_size, representation)
    spec = _spec(representation, memory, raw_size, edges_size, normalise, textons, patches_per_image, crop, infomax_units,
                 infomax_epochs, learning_rate, infomax_init, infomax_standardise, mb_params, seed)
    ds = Dataset.read(dataset)
    positions = select_frames(ds, sequences, places, every)
    model = build_model(spec.for_frames(*frame_size(ds)), textons=textons)
    rep, mem = model.representation, model.memory
    fit_dataset(model, ds, indices=positions, progress_desc=f"encoding ({rep.describe()})")
    mem.metadata["provenance"] = run_record(
        inputs={"dataset": str(dataset), **({"textons": str(textons)} if textons else {})},
        parameters={**model.get_params(), "kind": kind, "sequences": list(sequences), "places": list(places),
                    "every": every},
        timings_s={"total": time.perf_counter() - t0},
    )
    mem.save(output, overwrite=overwrite)
    article = {"infomax": "an Infomax", "mb": "a mushroom-body"}.get(kind, "a perfect")
    info(f"stored {len(positions)} frames of {ds.name} as {article} memory of {rep.describe()} "
         f"({mem.n_features_in_} values per view) in {output}")


@click.command("score")
@click.argument("memory", type=InputPath())
@click.argument("dataset", type=InputPath())
@output_option("The CSV to write (scores.csv); with --json, a JSON list of rows.", folder=False, stdout=True)
@textons_option("the one the memory was built with (checked against its recorded checksum)")
@_selection_options
@click.option("--rotations", is_flag=True,
              help="Panoramic datasets: score every column rotation of each frame (perfect: against every stored "
                   "panorama; Infomax: by its familiarity).")
@click.option("--metric", type=click.Choice(["ssd", "mad"]), default="ssd", show_default=True,
              help="With --rotations and a perfect memory: sum of squared (FFT) or mean absolute differences.")
@top_k_option(None, "perfect memory: listed in the CSV (stored row, file, index, familiarity)")
@click.option("--matrix", "matrix_path", type=click.Path(path_type=Path, dir_okay=False, readable=False), default=None,
              help="Perfect memory: also write every frame's familiarity to every stored view (FILE.npy, "
                   "frames × stored, float32).")
@json_option
@overwrite_option
def score(memory, dataset, output, textons, sequences, places, every, rotations, metric, top_k, matrix_path,
          as_json, overwrite):
    """Familiarity of the frames of DATASET against MEMORY.npz, one CSV row per frame.

    \b
    Examples:
      famcli score route-raw.npz arena -o scores.csv
      famcli score bob-route.npz bob-grid -o rotations.csv --rotations
    """
    from famcli.infra.atomic import atomic_file, check_output
    from famcli.dataset import Dataset
    from famcli.infra.errors import InputError
    from famcli.memory import load_memory
    import numpy as np

    from famcli.frames import score_frames, score_rotations, select_frames
    from famcli.model import load_model
    from famcli.infra.progress import info

    check_output(output, overwrite, inputs=[memory, dataset, textons], streams=True)
    if matrix_path is not None:
        if not matrix_path.name.endswith(".npy"):
            raise InputError(f"--matrix {matrix_path}: the file name must end in .npy (numpy adds it otherwise)")
        if matrix_path.resolve() == Path(output).resolve():
            raise InputError(f"--matrix {matrix_path} is also the -o CSV")
        check_output(matrix_path, overwrite, inputs=[memory, dataset, textons])
    if rotations and (top_k is not None or matrix_path is not None):
        raise InputError("--top-k and --matrix score views as they are; they do not combine with --rotations")
    mem = load_memory(memory)
    if not mem.representation:
        raise InputError(f"{memory} does not record its representation; rebuild it with famcli build-memory")
    if textons is not None and mem.representation.get("name") != "textons":
        raise InputError(f"--textons applies to a memory of texton vectors; {memory} holds "
                         f"{mem.representation.get('name')} vectors (leave --textons out)")
    if rotations and mem.kind != "perfect" and metric != "ssd":
        raise InputError(f"--metric {metric} compares views with stored panoramas; an {mem.kind} memory scores "
                         "each rotation by its own familiarity (leave --metric out)")
    model = load_model(mem, textons=textons, path=memory)
    ds = Dataset.read(dataset)
    positions = select_frames(ds, sequences, places, every)
    _check_views_match(mem, memory, ds, positions)
    matrix = None
    if rotations:
        table = score_rotations(model, ds, indices=positions, metric=metric, progress_desc="rotation scans")
    elif top_k is None and matrix_path is None:
        table = score_frames(model, ds, indices=positions, progress_desc=f"encoding ({model.representation.describe()})")
    else:
        table, matrix = _score_with_matches(model, ds, positions, top_k, matrix_path is not None)
    from famcli.cli.output import write_table_file

    with atomic_file(output, overwrite=overwrite, streams=True) as tmp:  # -o -: standard output
        write_table_file(table, tmp, as_json)
        if matrix is not None:
            with atomic_file(matrix_path, overwrite=overwrite) as tmp_matrix, open(tmp_matrix, "wb") as fh:
                np.save(fh, matrix)
    info(f"scored {len(table)} frames of {ds.name} against {memory} → {output}"
         + (f" (familiarity matrix {matrix.shape[0]} × {matrix.shape[1]} → {matrix_path})" if matrix is not None else ""))


def _score_with_matches(model, ds, positions, top_k, want_matrix):
    """score_frames' table plus the top-K stored views per frame and/or the frames × stored familiarity matrix."""
    import numpy as np

    from famcli.analysis.route import stored_score_matrix, stored_top_matches
    from famcli.infra.errors import InputError, ParameterError
    from famcli.frames import encode_dataset, score_frames

    mem = model.memory
    if mem.kind != "perfect":
        raise InputError(f"--top-k and --matrix need a perfect memory: this {mem.kind} memory gives one familiarity "
                         "per view, not one per stored view")
    X = encode_dataset(ds, model, indices=positions, progress_desc=f"encoding ({model.representation.describe()})")
    table = score_frames(model, ds, indices=positions, vectors=X)
    try:
        matrix = stored_score_matrix(mem, X).astype(np.float32) if want_matrix else None
        if top_k is not None:
            frames = (mem.metadata or {}).get("stored_frames") or {}
            files, index = frames.get("file") or [], frames.get("index") or []
            known = len(files) == mem.n_stored and len(index) == mem.n_stored
            rows, familiarity = stored_top_matches(mem, X, top_k)
            for j in range(rows.shape[1]):
                table[f"match_{j + 1}_stored"] = rows[:, j]
                table[f"match_{j + 1}_file"] = [files[r] for r in rows[:, j]] if known else ""
                table[f"match_{j + 1}_index"] = [index[r] for r in rows[:, j]] if known else None
                table[f"match_{j + 1}_familiarity"] = familiarity[:, j]
    except ParameterError as exc:
        raise InputError(str(exc)) from None
    return table, matrix


def _check_views_match(mem, memory_path, ds, positions) -> None:
    """The views must be encoded from frames shaped as the memory's were (its ``image_size``, after its crop).

    The representation is rebuilt from the memory, so it always agrees; what can
    differ is the frames. Another aspect ratio means another camera geometry
    (raw pixels resized to the same grid would compare different things): an
    error. Another size at the same aspect ratio is a note.
    """
    from famcli.infra.errors import InputError
    from famcli.features import crop as crops
    from famcli.infra.progress import info

    stored = (mem.metadata or {}).get("image_size")
    if not stored or len(stored) != 2:
        return
    frame = crops.apply(ds.read_image(int(positions[0]))[None], (mem.metadata or {}).get("crop"))
    height, width = int(frame.shape[1]), int(frame.shape[2])
    stored_w, stored_h = int(stored[0]), int(stored[1])
    if (width, height) == (stored_w, stored_h):
        return
    crop = " after the memory's crop" if (mem.metadata or {}).get("crop") else ""
    if abs(width * stored_h - height * stored_w) > 0.01 * stored_w * height:
        raise InputError(f"{memory_path} was built from {stored_w}x{stored_h}-pixel frames, but the frames of "
                         f"{ds.root} are {width}x{height}{crop}: another aspect ratio, so the views would be encoded "
                         "from another camera geometry than the memory's")
    info(f"note: {memory_path} was built from {stored_w}x{stored_h}-pixel frames, the frames of {ds.root} are "
         f"{width}x{height}{crop} (same aspect ratio; resized by the representation)")
