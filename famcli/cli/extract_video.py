"""``famcli extract video``: videos → dataset (one sequence per video)."""

from __future__ import annotations

import click

from famcli.cli.options import (
    InputPath,
    at_option,
    end_option,
    every_option,
    flip_option,
    gray_option,
    hfov_option,
    jpeg_option,
    max_pixels_option,
    output_option,
    overwrite_option,
    rotate_option,
    size_option,
    start_heading_option,
    start_option,
)

__all__ = ["video"]


@click.command("video")
@click.argument("videos", nargs=-1, required=True, type=InputPath())
@output_option("Dataset folder to write.")
@every_option
@click.option("--fps", type=float, default=None, help="Keep the frames nearest to a 1/F grid instead of --every.")
@start_option
@end_option
@size_option()
@rotate_option
@flip_option
@gray_option
@click.option("--rotation", is_flag=True, help="Label each video's span as one uniform 360° turn on the spot.")
@start_heading_option
@click.option("--direction", type=click.Choice(["ccw", "cw"]), default="ccw", show_default=True,
              help="Turn direction of a --rotation (ccw = turning left, heading increasing).")
@click.option("--place", default=None, help="Place name of the (single) video; needs --at.")
@at_option
@click.option("--placements", type=InputPath(), default=None,
              help="CSV: video (file name or stem), place, x, y[, z, start_heading_deg].")
@hfov_option(default=None)
@jpeg_option
@max_pixels_option
@overwrite_option
def video(videos, output, every, fps, start_s, end_s, size, rotate_deg, flip, gray, rotation, start_heading_deg, direction,
          place, at, placements, hfov_deg, jpeg, max_pixels, overwrite):
    """Extract frames from VIDEO files (any container/codec OpenCV's FFmpeg reads) into one dataset.

    Decoding is sequential; times come from the container. With --rotation,
    heading = start + d·360·(t − t_first)/(t_last − t_first + 1/fps).
    """
    from famcli.cli.output import check_stdout, echo_dataset_summary
    from famcli.infra.atomic import check_output
    from famcli.sources.video_extract import extract_videos

    check_output(output, overwrite, inputs=[*videos, placements])
    check_stdout()

    if fps is not None and every != 1:
        raise click.UsageError("give either --every or --fps, not both", ctx=click.get_current_context())
    extract_videos(
        videos, output, every=every, fps=fps, start_s=0.0 if start_s is None else start_s, end_s=end_s, size=size, gray=gray,
        rotation=rotation, start_heading_deg=start_heading_deg, direction=direction, place=place,
        at=at, placements=placements, hfov_deg=hfov_deg, image_format="jpg" if jpeg else "png",
        overwrite=overwrite, max_pixels=max_pixels, rotate_deg=rotate_deg, flip=flip,
    )
    echo_dataset_summary(output)
