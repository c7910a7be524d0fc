"""``famcli extract images``: a folder of images → dataset."""

from __future__ import annotations

import click

from famcli.cli.options import (InputPath, follow_symlinks_option, gray_option, jpeg_option, max_pixels_option,
                                output_option, overwrite_option, size_option)

__all__ = ["images"]


@click.command("images")
@click.argument("directory", type=InputPath())
@output_option("Dataset folder to write.")
@click.option("--poses", type=InputPath(), default=None,
              help="CSV joined by file name: column file + any of t, x, y, z, heading_deg, pitch_deg, roll_deg, place.")
@size_option()
@gray_option
@jpeg_option
@max_pixels_option
@follow_symlinks_option
@overwrite_option
def images(directory, output, poses, size, gray, jpeg, max_pixels, follow_symlinks, overwrite):
    """Turn the images in DIRECTORY (png, jpg, jpeg, bmp, tif; natural order: img2 before img10) into a dataset.

    The sequence is the folder's name.
    """
    from famcli.cli.output import check_stdout, echo_dataset_summary
    from famcli.sources.images import extract_images

    check_stdout()  # the summary goes to stdout: a closed one is refused before any work
    extract_images(directory, output, poses=poses, size=size, gray=gray, image_format="jpg" if jpeg else "png",
                   overwrite=overwrite, max_pixels=max_pixels, follow_symlinks=follow_symlinks)
    echo_dataset_summary(output)
