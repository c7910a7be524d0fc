"""Options shared between commands (defined once, like rasterio's ``rio``)."""

from __future__ import annotations

import math

import click

from famcli.limits import MAX_FRAME_PIXELS, MAX_FRAMES

__all__ = ["smoothing_option", "smoothing_spans_option", "tie_tolerance_option", "overwrite_option", "size_option", "jobs_option", "seed_option", "max_pixels_option", "max_frames_option", "parse_size", "parse_xy", "SIZE"]


def parse_size(text: str | None) -> tuple[int, int] | None:
    """Parse ``WxH`` (e.g. ``64x36``) into (width, height)."""
    if text is None:
        return None
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
    except ValueError:
        raise click.BadParameter(f"{text!r} is not WxH (e.g. 64x36)") from None
    if w <= 0 or h <= 0:
        raise click.BadParameter(f"{text!r}: width and height must be positive")
    return w, h


def parse_xy(text: str | None, option: str = "X,Y") -> tuple[float, float] | None:
    """Parse ``X,Y`` in metres (finite numbers); an error names ``option`` (``--at``) and exits 1."""
    from famcli.errors import InputError

    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"{option}: {text!r} is not X,Y (e.g. 1.0,2.0)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(f"{option}: {text!r}: X and Y must be finite numbers of metres")
    return x, y


class _SizeType(click.ParamType):
    name = "WxH"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            return parse_size(value)
        except click.BadParameter as exc:
            self.fail(str(exc.message), param, ctx)


SIZE = _SizeType()

overwrite_option = click.option("--overwrite", is_flag=True, help="Replace an existing output.")
size_option = click.option("--size", type=SIZE, default=None, help="Resize frames to WxH pixels (INTER_AREA).")
jobs_option = click.option("--jobs", "-j", type=click.IntRange(1, None), default=1, show_default=True,
                           help="Parallel workers.")
seed_option = click.option("--seed", type=int, default=0, show_default=True, help="Random seed (runs repeat exactly).")

# Caps for the rare real need (famcli/limits.py); one name in every command.
max_pixels_option = click.option("--max-pixels", type=click.IntRange(1, None), default=MAX_FRAME_PIXELS, show_default=True,
                                 help="Refuse frames of more pixels (width x height) than this.")
max_frames_option = click.option("--max-frames", type=click.IntRange(1, None), default=MAX_FRAMES, show_default=True,
                                 help="Refuse outputs of more frames than this.")

# Smoothing of familiarity curves (famcli.analysis.rotation.smooth_curves): the span's unit follows the reading.
smoothing_option = click.option(
    "--smoothing", type=click.Choice(["circular", "matlab"]), default="circular", show_default=True,
    help="Smoothing reading: circular (moving average that wraps round the turn, span in degrees) or matlab "
         "(MATLAB smooth(y, span) on the 0…360° array, span in samples; the thesis's Figs. 10–12).")
smoothing_spans_option = click.option(
    "--smoothing-spans", default="0,10,20,30,40,50,60,70,80,90", show_default=True,
    help="Moving-average spans for the smoothing sweep (Fig. 10), in the unit of --smoothing: degrees for "
         "circular, samples (headings) for matlab; 0 is no smoothing.")
tie_tolerance_option = click.option(
    "--tie-tolerance", type=click.FloatRange(0, None), default=0.0, show_default=True,
    help="A rise smaller than T x (max - min of the curve) above the lowest value reached does not end a basin "
         "of attraction (0: the thesis's rule).")
