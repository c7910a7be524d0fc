"""``famcli extract panorama``: equirectangular panoramas → rotation-on-the-spot dataset."""

from __future__ import annotations

import click

from famcli.cli.options import (
    InputPath,
    at_option,
    gray_option,
    hfov_option,
    jpeg_option,
    max_frames_option,
    max_pixels_option,
    output_option,
    overwrite_option,
    size_option,
    step_option,
    supersample_option,
)

__all__ = ["panorama"]


@click.command("panorama")
@click.argument("panoramas", nargs=-1, required=True, type=InputPath())
@output_option("Dataset folder to write.")
@step_option()
@hfov_option()
@size_option(help="View size WxH in pixels [default: 320x180].")
@supersample_option
@click.option("--pitch", "pitch_deg", type=float, default=0.0, show_default=True, help="Camera pitch in degrees (positive looks down).")
@at_option
@click.option("--placements", type=InputPath(), default=None,
              help="CSV: file (or stem), place, x, y[, z, heading_deg = capture heading].")
@click.option("--capture-heading", "capture_heading_deg", type=float, default=0.0, show_default=True,
              help="World heading the panorama's centre column faces (panoramas not in --placements).")
@gray_option
@jpeg_option
@max_pixels_option
@max_frames_option
@overwrite_option
def panorama(panoramas, output, step_deg, hfov_deg, size, supersample, pitch_deg, at, placements, capture_heading_deg, gray, jpeg,
             max_pixels, max_frames, overwrite):
    """Cut pinhole views at headings 0, STEP, … < 360° out of each panorama (one place each).

    Radiance .hdr files are tone-mapped (Reinhard global operator, key 0.18, sRGB);
    JPEG/PNG are used as they are. The default view is 320x180 pixels with a 90° field of view,
    cut at 4x its size and shrunk by area averaging (--supersample).
    """
    from famcli.infra.atomic import check_output
    from famcli.camera import Camera
    from famcli.cli.output import check_stdout, echo_dataset_summary
    from famcli.sources.panorama import extract_panoramas

    check_output(output, overwrite, inputs=[*panoramas, placements])
    check_stdout()
    width, height = size or (320, 180)
    camera = Camera(width, height, hfov_deg)  # a ParameterError names hfov_deg, reported as --hfov
    extract_panoramas(
        panoramas, output, camera=camera, step_deg=step_deg, pitch_deg=pitch_deg, at=at,
        placements=placements, capture_heading_deg=capture_heading_deg, gray=gray,
        image_format="jpg" if jpeg else "png", overwrite=overwrite, max_pixels=max_pixels, max_frames=max_frames,
        supersample=supersample,
    )
    echo_dataset_summary(output)
