"""``famcli datasets render``: a world rendered as a Cyberzoo-style recording."""

from __future__ import annotations

from pathlib import Path

import click

from famcli.cli.options import (
    capture_height_option,
    load_world_with_room,
    room_box_option,
    ROUTE_KINDS_TYPE,
    complete_world,
    deprecated,
    figure_options,
    height_option,
    hfov_option,
    jobs_option,
    max_pixels_option,
    output_option,
    render_supersample_option,
    overwrite_option,
    route_length_option,
    seed_option,
    size_option,
    start_heading_option,
)

__all__ = ["render"]


class _GridType(click.ParamType):
    """``N`` (an N × N grid) or ``NXxNY`` (NX places along x, NY along y; thesis Table I: 11x21)."""

    name = "N|NXxNY"

    def get_metavar(self, param, ctx=None):
        return self.name

    def convert(self, value, param, ctx):
        if isinstance(value, (int, tuple)):
            return value
        text = str(value).strip().lower()
        try:
            parts = [int(v) for v in text.split("x")]
        except ValueError:
            self.fail(f"{value!r} is not N or NXxNY (e.g. 5 or 11x21)", param, ctx)
        if len(parts) not in (1, 2):
            self.fail(f"{value!r} is not N or NXxNY (e.g. 5 or 11x21)", param, ctx)
        if min(parts) < 1:
            self.fail(f"{value!r}: a grid needs at least 1 place per side", param, ctx)
        return parts[0] if len(parts) == 1 else (parts[0], parts[1])


@click.command("render")
@click.argument("world_spec", metavar="WORLD", shell_complete=complete_world)
@output_option("Recording folder to create.")
@click.option("--layout", type=click.Choice(["cyberzoo"]), default="cyberzoo", show_default=True,
              help="What to record (the thesis's Cyberzoo validation layout).")
@click.option("--grid", type=_GridType(), default="5", show_default=True,
              help="Rotation places per side (N: N×N), or NXxNY: NX along x by NY along y.")
@click.option("--spacing", "spacing_m", type=float, default=None,
              help="Metres between rotation places [default: 1, shrunk to fit a small world].")
@click.option("--headings", type=click.IntRange(4, None), default=72, show_default=True,
              help="Frames per full turn (72 = 5° steps).")
@size_option("160x90", help="Rendered frame size WxH in pixels.")
@render_supersample_option
@hfov_option()
@height_option()
@room_box_option
@capture_height_option
@start_heading_option
@click.option("--translation-grid", type=_GridType(), default="7", show_default=True,
              help="Stills per side of the translation grid (N: N×N), or NXxNY: NX along x by NY along y.")
@click.option("--translation-spacing", "translation_spacing_m", type=float, default=None,
              help="Metres between stills [default: the rotation grid's extent].")
@click.option("--heading", "translation_heading_deg", type=float, default=0.0, show_default=True,
              help="Heading of the translation stills, degrees.")
@click.option("--routes", "routes", type=ROUTE_KINDS_TYPE, default="straight,turns,alternating,half-circle",
              show_default=True, help="Route kinds to record as bags (comma-separated, or none).")
@route_length_option("4, shrunk to fit a small world")
@click.option("--turns", type=click.Choice(["videos", "dataset"]), default="videos", show_default=True,
              help="Write the turns as MP4 videos with placements.csv (extracted as a real camera's are, with "
                   "famcli extract video), or as a dataset of frames labelled with place and heading (a "
                   "simulator's frames: no video compression, nothing to extract).")
@click.option("--fps", type=float, default=10.0, show_default=True, help="Frame rate of videos and bags.")
@click.option("--bag-format", type=click.Choice(["ros2", "ros1"]), default="ros2", show_default=True,
              help="Route bags as ROS 2 bag folders (SQLite) or ROS 1 .bag files.")
@seed_option
@click.option("--wobble-m", type=float, default=0.0, show_default=True, help="Camera height wobble amplitude, m.")
@click.option("--yaw-jitter-deg", type=float, default=0.0, show_default=True,
              help="σ of per-frame heading jitter, degrees.")
@click.option("--exposure-drift", type=float, default=0.0, show_default=True,
              help="Relative amplitude of a slow exposure drift (0.1 = ±10%).")
@click.option("--noise-sigma", type=float, default=0.0, show_default=True, help="Sensor noise σ, 8-bit levels.")
@click.option("--motion-blur", type=float, default=0.0, show_default=True,
              help="Fraction (0–1) of each frame's image motion smeared.")
@click.option("--quality", "jpeg_quality", type=int, default=None, help="JPEG round trip of every frame at Q (1–100).")
@max_pixels_option
@figure_options(150)
@jobs_option
@overwrite_option
@deprecated("--route-length", "--route-length-m", "route_length_m", "datasets render")
def render(world_spec: str, output: Path, layout: str, grid, spacing_m, headings: int, size, supersample: int, hfov_deg: float,
           height_m, room_box_m, capture_height_m, start_heading_deg: float, translation_grid, translation_spacing_m,
           translation_heading_deg: float, routes: tuple[str, ...], route_length_m: float, turns: str, fps: float, bag_format: str,
           seed: int, wobble_m: float, yaw_jitter_deg: float, exposure_drift: float, noise_sigma: float,
           motion_blur: float, jpeg_quality, max_pixels: int, figure_format: str, dpi: float, jobs: int,
           overwrite: bool) -> None:
    """Render WORLD (photo-room, sports-hall, panorama-room:NAME) as a recording.

    \b
    Writes OUT/rotation/*.mp4 + placements.csv (or, with --turns dataset, OUT/rotation/
    as a dataset), OUT/translation/ (a dataset),
    OUT/routes/<kind>/ (ROS bags with image and PoseStamped topics), OUT/README.md
    (how to extract it) and OUT/run.json.
    """
    from famcli.infra.atomic import check_output
    from famcli.camera import Camera
    from famcli.infra.limits import check_frame_size
    from famcli.infra.progress import info
    from famcli.render import CyberzooLayout, Realism, render_recording
    kinds = routes
    check_frame_size(size[0] * supersample, size[1] * supersample, max_pixels)
    check_output(output, overwrite, inputs=[world_spec, world_spec.partition(":")[2] or None])  # fail before the (possibly slow) world is loaded
    lay = CyberzooLayout(grid=grid, spacing_m=spacing_m, headings=headings, translation_grid=translation_grid,
                         translation_spacing_m=translation_spacing_m, translation_heading_deg=translation_heading_deg,
                         start_heading_deg=start_heading_deg, height_m=height_m, routes=kinds,
                         route_length_m=route_length_m, fps=fps, bag_format=bag_format, turns=turns,
                         supersample=supersample, seed=seed)
    real = Realism(wobble_m=wobble_m, yaw_jitter_deg=yaw_jitter_deg, exposure_drift=exposure_drift,
                   noise_sigma=noise_sigma, motion_blur=motion_blur, jpeg_quality=jpeg_quality, seed=seed)
    camera = Camera(int(size[0]), int(size[1]), float(hfov_deg))
    world = load_world_with_room(world_spec, room_box_m, capture_height_m)
    summary = render_recording(world, output, camera, lay, real, world_spec=world_spec, overwrite=overwrite,
                               figure_format=figure_format, dpi=dpi, n_jobs=jobs)
    for note in summary["notes"]:
        info(f"note: {note}")
    info(f"wrote {output}: {summary['places']} turns, {summary['translation_places']} stills, "
         f"{len(summary['routes'])} route bags ({summary['frames']} frames); see {output / 'README.md'}")
