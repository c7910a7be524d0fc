"""``famcli train-textons DATASET... -o DICT.npz``: a texton dictionary from datasets' frames.

Beside ``DICT.npz`` it writes ``DICT.png`` (the textons as a mosaic, thesis
Fig. 5b), ``DICT-histogram.png`` (one frame and its texton histogram, Fig. 5c)
and ``DICT.run.json`` (provenance). All four are built as temporary files and
renamed into place together, so a failed run leaves none of them.
"""

from __future__ import annotations

import contextlib
import json
import time
from pathlib import Path

import click

from famcli.cli.options import (InputPath, deprecated, every_option, figure_options, n_textons_option,
                                output_option, overwrite_option, seed_option)

__all__ = ["train_textons", "output_paths"]


def output_paths(output: Path, figure_format: str = "png") -> dict[str, Path]:
    """The files ``train-textons -o OUTPUT`` writes: npz, mosaic, histogram (in ``figure_format``), run."""
    output = Path(output)
    stem = output.name[: -len(output.suffix)] if output.suffix else output.name
    return {
        "npz": output,
        "mosaic": output.with_name(f"{stem}.{figure_format}"),
        "histogram": output.with_name(f"{stem}-histogram.{figure_format}"),
        "run": output.with_name(f"{stem}.run.json"),
    }


@click.command("train-textons")
@click.argument("datasets", nargs=-1, required=True, metavar="DATASET...", type=InputPath())
@output_option("The dictionary to write (DICT.npz); DICT.png, DICT-histogram.png and DICT.run.json go beside it.",
               folder=False)
@click.option("--patch-size", type=click.IntRange(1, None), default=5, show_default=True,
              help="Side of the square patches in pixels.")
@n_textons_option
@click.option("--patches-per-image", type=click.IntRange(1, None), default=2000, show_default=True,
              help="k-means: random patches sampled from each frame.")
@every_option
@click.option("--max-patches", type=click.IntRange(1, None), default=1_000_000, show_default=True,
              help="Cluster at most this many patches (a uniform sample of all sampled patches).")
@click.option("--n-init", type=click.IntRange(1, None), default=3, show_default=True,
              help="k-means++ restarts (the best is kept).")
@seed_option
@click.option("--gray/--color", "gray", default=True, show_default=True,
              help="Greyscale patches (thesis) or RGB patches.")
@click.option("--minibatch/--no-minibatch", default=None,
              help="Force MiniBatchKMeans (or full KMeans); default: MiniBatchKMeans above 100,000 patches.")
@figure_options()
@overwrite_option
@deprecated("--textons", "--n-textons", "n_textons", "train-textons")
def train_textons(datasets, output, patch_size, n_textons, patches_per_image, every, max_patches, n_init, seed,
                  gray, minibatch, figure_format, dpi, overwrite):
    """Train a texton dictionary (k-means on patches sampled from every frame of DATASETs).

    \b
    Example:
      famcli train-textons arena -o textons.npz --n-textons 50 --patch-size 5
    """
    from famcli.infra.atomic import atomic_file, check_output
    from famcli.dataset import Dataset
    from famcli.infra.errors import InputError
    from famcli.features.texton_figures import save_histogram_figure, save_texton_mosaic
    from famcli.features.texton_histogram import TextonHistogram
    from famcli.features.textons import TextonDictionary
    from famcli.infra.progress import info, progress
    from famcli.infra.provenance import run_record
    from famcli.cli.output import check_stdout, echo_text

    paths = output_paths(output, figure_format)
    for p in paths.values():  # refuse before spending minutes on k-means
        check_output(p, overwrite, inputs=datasets)
    check_stdout()  # and a closed stdout, where the report goes
    opened = [Dataset.read(d) for d in datasets]
    selections = [list(range(0, len(ds), every)) for ds in opened]
    total = sum(len(s) for s in selections)
    if total == 0:
        raise InputError(f"no frames selected in {', '.join(str(d) for d in datasets)}: nothing to train textons on")

    bar = progress(total=total, desc="sampling patches", unit="frame")

    def frames():
        for ds, sel in zip(opened, selections):
            for i in sel:
                yield ds.read_image(i)
                bar.update(1)
        bar.close()  # sampling is done: k-means shows its own bar

    dictionary = TextonDictionary(n_textons=n_textons, patch_size=patch_size, gray=gray,
                                  patches_per_image=patches_per_image, n_init=n_init, minibatch=minibatch,
                                  max_patches=max_patches, random_state=seed)
    t0 = time.perf_counter()
    try:
        dictionary.fit(frames())
    finally:
        bar.close()  # before any error line, so "Error: …" starts a line of its own
    t_fit = time.perf_counter() - t0
    info(f"{dictionary.algorithm_}: {n_textons} textons from {dictionary.n_patches_} patches of {dictionary.n_images_} "
         f"frames ({t_fit:.1f} s, inertia {dictionary.inertia_:.4g})")

    first = next(i for i, s in enumerate(selections) if s)
    example_ds, example_i = opened[first], selections[first][0]
    example = example_ds.read_image(example_i)
    t1 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        tmp = {k: stack.enter_context(atomic_file(p, overwrite=overwrite)) for k, p in paths.items()}
        dictionary.write_npz(tmp["npz"])
        save_texton_mosaic(dictionary, tmp["mosaic"], dpi=dpi, figure_format=figure_format)
        save_histogram_figure(TextonHistogram(dictionary), example, tmp["histogram"], dpi=dpi, figure_format=figure_format,
                              title=f"texton histogram of {example_ds.name}/{example_ds.frames['file'].iat[example_i]}")
        record = run_record(
            inputs={f"dataset_{k}": str(d) for k, d in enumerate(datasets)},
            parameters={**dictionary.get_params(), "every": every},
            timings_s={"fit": t_fit, "write": time.perf_counter() - t1},
            outputs={k: str(p) for k, p in paths.items() if k != "run"},
            dictionary={"checksum": dictionary.checksum(), "n_patches": dictionary.n_patches_,
                        "n_images": dictionary.n_images_, "inertia": dictionary.inertia_,
                        "n_iter": dictionary.n_iter_, "algorithm": dictionary.algorithm_},
            example={"dataset": str(example_ds.root), "file": example_ds.frames["file"].iat[example_i]},
        )
        tmp["run"].write_text(json.dumps(record, indent=2) + "\n")
    echo_text(f"wrote {paths['npz']} ({n_textons} textons of {patch_size}x{patch_size}, checksum "
              f"{dictionary.checksum()[:12]}), {paths['mosaic'].name}, {paths['histogram'].name}, {paths['run'].name}",
              written=paths["npz"])
