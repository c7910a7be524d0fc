"""``famcli build-memory`` and ``famcli score``: familiarity memories from datasets, and scores."""

from __future__ import annotations

import time
from pathlib import Path

import click

from famcli.cli.options import deprecated, every_option, model_options, output_option, overwrite_option, textons_option

__all__ = ["build_memory", "score"]

def _selection_options(fn):
    fn = every_option(fn)
    fn = click.option("--place", "places", multiple=True, metavar="P", help="Only frames of place P (repeatable).")(fn)
    fn = click.option("--sequence", "sequences", multiple=True, metavar="S",
                      help="Only frames of sequence S (repeatable).")(fn)
    return fn


def _representation(name, raw_size, edges_size, textons, patches_per_image, seed):
    from famcli.errors import InputError
    from famcli.features import make_representation

    if raw_size is not None and name != "raw":
        raise InputError(f"--raw-size applies to --representation raw, not {name}")
    if edges_size is not None and name != "edges":
        raise InputError(f"--edges-size applies to --representation edges, not {name}")
    if textons is not None and name != "textons":
        raise InputError(f"--textons applies to --representation textons, not {name}")
    if patches_per_image is not None and name != "textons":
        raise InputError(f"--patches-per-image applies to --representation textons, not {name}")
    if name == "textons":
        return make_representation("textons", dictionary=textons, patches_per_image=patches_per_image, random_state=seed)
    size = raw_size if name == "raw" else edges_size
    if size is not None:
        return make_representation(name, size=size)
    return make_representation(name)


def _size_alias(raw_size, edges_size, representation):
    """The deprecated ``--size`` stood for the raw or the edges size: give it to the one in use."""
    aliased = click.get_current_context().meta.get("famcli.aliased", {})
    if aliased.get("raw_size") == "--size" and representation == "edges" and edges_size is None:
        return None, raw_size
    return raw_size, edges_size


@click.command("build-memory")
@click.argument("dataset", type=click.Path(path_type=Path))
@output_option("The memory file to write (MEMORY.npz).", folder=False)
@model_options(many=False, crop=None, textons_role="needed for --representation textons")
@_selection_options
@overwrite_option
@deprecated("--kind", "--memory", "memory", "build-memory")
@deprecated("--novelty", "--infomax-units", "infomax_units", "build-memory")
@deprecated("--epochs", "--infomax-epochs", "infomax_epochs", "build-memory")
@deprecated("--size", "--raw-size", "raw_size", "build-memory")
def build_memory(dataset, output, representation, memory, raw_size, edges_size, textons, patches_per_image, crop,
                 infomax_units, infomax_epochs, learning_rate, sequences, places, every, seed, overwrite):
    """Encode the frames of DATASET and store them in a familiarity memory (MEMORY.npz).

    \b
    Examples:
      famcli build-memory route -o route-raw.npz --representation raw --raw-size 64x36
      famcli build-memory route -o route-im.npz --representation raw --memory infomax --crop centre-third
    """
    from famcli.atomic import check_output
    from famcli.dataset import Dataset
    from famcli.features.encode import parse_crop
    from famcli.memory.io import save_memory
    from famcli.memory.pipeline import build_memory as _build, select_frames
    from famcli.progress import info
    from famcli.provenance import run_record

    t0 = time.perf_counter()
    check_output(output, overwrite, inputs=[dataset, textons])
    kind = memory
    raw_size, edges_size = _size_alias(raw_size, edges_size, representation)
    if raw_size is None and representation == "raw" and kind == "infomax":
        raw_size = (16, 12)  # the thesis's Infomax input (192 values), as --raw-size says
    fr = parse_crop(crop)
    ds = Dataset.read(dataset)
    positions = select_frames(ds, sequences, places, every)
    rep = _representation(representation, raw_size, edges_size, textons, patches_per_image, seed)
    params = {"n_novelty": infomax_units, "epochs": infomax_epochs, "learning_rate": learning_rate,
              "random_state": seed} if kind == "infomax" else {}
    mem = _build(ds, rep, kind=kind, indices=positions, crop=fr, memory_params=params,
                 progress_desc=f"encoding ({rep.describe()})")
    mem.metadata["provenance"] = run_record(
        inputs={"dataset": str(dataset), **({"textons": str(textons)} if textons else {})},
        parameters={"representation": rep.get_params(), "kind": kind, "memory": mem.get_params(),
                    "sequences": list(sequences), "places": list(places), "every": every, "crop": fr},
        timings_s={"total": time.perf_counter() - t0},
    )
    save_memory(mem, output, overwrite=overwrite)
    article = "an Infomax" if kind == "infomax" else "a perfect"
    info(f"stored {len(positions)} frames of {ds.name} as {article} memory of {rep.describe()} "
         f"({mem.n_features_in_} values per view) in {output}")


@click.command("score")
@click.argument("memory", type=click.Path(path_type=Path))
@click.argument("dataset", type=click.Path(path_type=Path))
@output_option("The CSV to write (scores.csv).", folder=False)
@textons_option("the one the memory was built with (checked against its recorded checksum)")
@_selection_options
@click.option("--rotations", is_flag=True,
              help="Panoramic datasets: scan every column rotation of each frame against the stored panoramas.")
@click.option("--metric", type=click.Choice(["ssd", "mad"]), default="ssd", show_default=True,
              help="With --rotations: sum of squared (FFT) or mean absolute differences.")
@overwrite_option
def score(memory, dataset, output, textons, sequences, places, every, rotations, metric, overwrite):
    """Familiarity of the frames of DATASET against MEMORY.npz, one CSV row per frame.

    \b
    Examples:
      famcli score route-raw.npz arena -o scores.csv
      famcli score bob-route.npz bob-grid -o rotations.csv --rotations
    """
    from famcli.atomic import atomic_file, check_output
    from famcli.dataset import Dataset
    from famcli.features import representation_from_params
    from famcli.memory.io import load_memory
    from famcli.memory.pipeline import score_frames, score_rotations, select_frames
    from famcli.progress import info

    from famcli.errors import InputError

    check_output(output, overwrite, inputs=[memory, dataset, textons])
    mem = load_memory(memory)
    if not mem.representation:
        raise InputError(f"{memory} does not record its representation; rebuild it with famcli build-memory")
    if textons is not None and mem.representation.get("name") != "textons":
        raise InputError(f"--textons applies to a memory of texton vectors; {memory} holds "
                         f"{mem.representation.get('name')} vectors (leave --textons out)")
    rep = representation_from_params(mem.representation, dictionary=textons)
    ds = Dataset.read(dataset)
    positions = select_frames(ds, sequences, places, every)
    _check_views_match(mem, memory, ds, positions)
    if rotations:
        table = score_rotations(mem, ds, rep, indices=positions, metric=metric, progress_desc="rotation scans")
    else:
        table = score_frames(mem, ds, rep, indices=positions, progress_desc=f"encoding ({rep.describe()})")
    with atomic_file(output, overwrite=overwrite) as tmp:
        table.to_csv(tmp, index=False, float_format="%.10g")
    info(f"scored {len(table)} frames of {ds.name} against {memory} → {output}")


def _check_views_match(mem, memory_path, ds, positions) -> None:
    """The views must be encoded from frames shaped as the memory's were (its ``image_size``, after its crop).

    The representation is rebuilt from the memory, so it always agrees; what can
    differ is the frames. Another aspect ratio means another camera geometry
    (raw pixels resized to the same grid would compare different things): an
    error. Another size at the same aspect ratio is a note.
    """
    from famcli.errors import InputError
    from famcli.features.encode import crop_images
    from famcli.progress import info

    stored = (mem.metadata or {}).get("image_size")
    if not stored or len(stored) != 2:
        return
    frame = crop_images(ds.read_image(int(positions[0]))[None], (mem.metadata or {}).get("crop"))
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
