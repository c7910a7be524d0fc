"""``famcli extract video``: videos → dataset (one sequence per video)."""

from __future__ import annotations

from pathlib import Path

import click

from famcli.cli.options import max_pixels_option, overwrite_option, parse_xy, size_option

__all__ = ["video"]


@click.command("video")
@click.argument("videos", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--output", "output", required=True, type=click.Path(path_type=Path), help="Dataset folder to write.")
@click.option("--every", type=click.IntRange(1, None), default=1, show_default=True, help="Keep every N-th frame.")
@click.option("--fps", type=float, default=None, help="Keep the frames nearest to a 1/F grid instead of --every.")
@click.option("--start", "start_s", type=float, default=0.0, show_default=True, help="Start of the span, seconds.")
@click.option("--end", "end_s", type=float, default=None, help="End of the span, seconds (default: the end).")
@size_option
@click.option("--gray", is_flag=True, help="Write greyscale frames.")
@click.option("--rotation", is_flag=True, help="Label each video's span as one uniform 360° turn on the spot.")
@click.option("--start-heading", "start_heading_deg", type=float, default=0.0, show_default=True,
              help="Heading of the first frame of a --rotation, degrees.")
@click.option("--direction", type=click.Choice(["ccw", "cw"]), default="ccw", show_default=True,
              help="Turn direction of a --rotation (ccw = turning left, heading increasing).")
@click.option("--place", default=None, help="Place name of the (single) video; needs --at.")
@click.option("--at", "at", default=None, metavar="X,Y", help="Position of the (single) video in metres.")
@click.option("--placements", type=click.Path(path_type=Path), default=None,
              help="CSV: video (file name or stem), place, x, y[, z, start_heading_deg].")
@click.option("--hfov", "hfov_deg", type=float, default=None, help="Camera's horizontal field of view, degrees (recorded).")
@click.option("--jpeg", is_flag=True, help="Write JPEG frames instead of PNG.")
@max_pixels_option
@overwrite_option
def video(videos, output, every, fps, start_s, end_s, size, gray, rotation, start_heading_deg, direction,
          place, at, placements, hfov_deg, jpeg, max_pixels, overwrite):
    """Extract frames from VIDEO files (any container/codec OpenCV's FFmpeg reads) into one dataset.

    Decoding is sequential; times come from the container. With --rotation,
    heading = start + d·360·(t − t_first)/(t_last − t_first + 1/fps).
    """
    from famcli.atomic import check_output
    from famcli.sources.video import extract_videos

    check_output(output, overwrite, inputs=[*videos, placements])

    if fps is not None and every != 1:
        raise click.UsageError("give either --every or --fps, not both")
    extract_videos(
        videos, output, every=every, fps=fps, start_s=start_s, end_s=end_s, size=size, gray=gray,
        rotation=rotation, start_heading_deg=start_heading_deg, direction=direction, place=place,
        at=parse_xy(at, "--at"), placements=placements, hfov_deg=hfov_deg, image_format="jpg" if jpeg else "png",
        overwrite=overwrite, max_pixels=max_pixels,
    )
    _summary(output)


def _summary(output: Path) -> None:
    from famcli.dataset import Dataset

    ds = Dataset.read(output, check_images=False)
    n_seq, n_places = len(ds.sequences()), len(ds.places())
    click.echo(f"{output}: {len(ds)} frames, {n_seq} sequence{'s' * (n_seq != 1)}, {n_places} place{'s' * (n_places != 1)}")
