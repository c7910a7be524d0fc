"""The option vocabulary: every concept has one name, one type and one help text in every command.

Like rasterio's ``rio/options.py``, options that more than one command takes are defined once here
and applied as decorators. String parsing (sizes, X,Y positions, crops, representation lists,
smoothing spans, control rates) happens in the click parameter types below, so a malformed value
is a click usage error naming the option, before any work starts.

Renamed options keep their old spelling for one release as a hidden alias (:func:`deprecated`)
that prints one line, ``Warning: --kind is deprecated; use --memory``, and then behaves as the new
option. :data:`RENAMES` lists them.

Library errors name the library's parameters (:class:`famcli.infra.errors.ParameterError`); the CLI reports
them with the option that stands for the parameter (:func:`famcli.cli.lazy.option_message`): the
option of that name, or one declaring it in its ``library_names`` (:class:`Option`).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any, Callable, Sequence

import click
from click.core import ParameterSource

from famcli.infra.limits import DEFAULT_SUPERSAMPLE, MAX_FRAME_PIXELS, MAX_FRAMES, MAX_SUPERSAMPLE

__all__ = [
    "Option", "InputPath", "deprecated", "RENAMES",
    "SIZE", "XY", "CROP", "REPRESENTATION", "REPRESENTATIONS", "SPANS", "SPEEDS", "RATE", "ROUTE_KINDS_TYPE",
    "parse_size", "parse_xy",
    "output_option", "overwrite_option", "jobs_option", "seed_option", "MAX_SEED", "follow_symlinks_option",
    "size_option", "every_option", "MAX_SPAN", "MAX_INFOMAX_UNITS", "MAX_INFOMAX_EPOCHS", "MAX_ROUTE_LENGTH_M",
    "hfov_option", "rotate_option", "flip_option", "room_box_option", "capture_height_option", "load_world_with_room", "supersample_option", "render_supersample_option", "start_option", "end_option", "gray_option", "jpeg_option", "at_option", "start_heading_option", "height_option",
    "route_length_option", "step_option",
    "representation_option", "representations_option", "memory_option", "raw_size_option",
    "edges_size_option", "textons_option", "n_textons_option", "patches_per_image_option", "crop_option",
    "infomax_units_option", "infomax_epochs_option", "learning_rate_option", "infomax_options", "model_options", "normalise_option",
    "infomax_init_option", "infomax_standardise_option", "infomax_memory_params", "mb_options", "memory_params_for",
    "max_pixels_option", "max_frames_option", "top_k_option", "MEMORIES", "REPRESENTATION_NAMES",
    "smoothing_option", "smoothing_spans_option", "tie_tolerance_option",
    "run_options", "add_run_options", "QUIET_HELP", "VERBOSE_HELP", "json_option",
    "BUILT_IN_WORLDS", "catalog_names", "complete_catalog", "complete_world",
]

# -- options that know their library names, and hidden deprecated aliases ----------------------------


class Option(click.Option):
    """A click option that also answers to library parameter names (``library_names``).

    A :class:`~famcli.infra.errors.ParameterError` naming one of them is reported with this option's flag.
    """

    def __init__(self, *args, library_names: Sequence[str] = (), **kwargs):
        super().__init__(*args, **kwargs)
        self.library_names = tuple(library_names)


class InputPath(click.Path):
    """A file or folder a command reads. famcli checks that it may be read (``Error: <path>: permission denied``,
    exit 1, as for every data file: famcli.infra.paths.check_readable), not click (a usage error, exit 2)."""

    def __init__(self, **kwargs):
        super().__init__(path_type=Path, readable=False, **kwargs)

    def convert(self, value, param, ctx):
        from famcli.infra.paths import check_readable

        path = super().convert(value, param, ctx)
        check_readable(path)
        return path


#: (command, old spelling, new spelling) of every renamed option; the old ones work for one release.
RENAMES: list[tuple[str, str, str]] = []


def deprecated(old: str, new: str, target: str, command: str, convert: Callable[[Any], Any] | None = None,
               **kwargs) -> Callable:
    """A hidden option ``old`` standing in for the option ``new`` (parameter ``target``) for one release.

    Given on the command line, it prints ``Warning: OLD is deprecated; use NEW`` on stderr and sets
    ``target`` as ``new`` would (the value is converted by the new option's type, after ``convert``
    for an alias whose values are spelled differently). Given together with ``new``, the later wins,
    as a repeated option does.
    """
    RENAMES.append((command, old, new))
    name = "_deprecated_" + old.lstrip("-").replace("-", "_")

    def callback(ctx: click.Context, param: click.Parameter, value: Any) -> None:
        if ctx.get_parameter_source(param.name) not in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT):
            return
        from famcli.infra.progress import warn

        warn(f"{old} is deprecated; use {new}")
        if convert is not None:
            value = convert(value)
        canonical = next(p for p in ctx.command.params if p.name == target)
        try:
            ctx.params[target] = canonical.type_cast_value(ctx, value)
        except click.BadParameter as exc:
            exc.param = param  # name the spelling the user typed
            raise
        ctx.set_parameter_source(target, ParameterSource.COMMANDLINE)
        ctx.meta.setdefault("famcli.aliased", {})[target] = old

    return click.option(old, name, hidden=True, expose_value=False, callback=callback, **kwargs)


# -- parameter types --------------------------------------------------------------------------------


def parse_size(text: str | None, width_only: bool = False) -> tuple[int, int] | None:
    """Parse ``WxH`` (e.g. ``64x36``) into (width, height); with ``width_only``, ``Wx`` gives (width, None)."""
    if text is None:
        return None
    try:
        w, h = text.lower().split("x")
        if width_only and h.strip() == "":
            if int(w) <= 0:
                raise click.BadParameter(f"{text!r}: the width must be positive")
            return int(w), None
        w, h = int(w), int(h)
    except ValueError:
        raise click.BadParameter(f"{text!r} is not WxH (e.g. 64x36)" + (" or Wx (e.g. 64x)" if width_only else "")) from None
    if w <= 0 or h <= 0:
        raise click.BadParameter(f"{text!r}: width and height must be positive")
    return w, h


def parse_xy(text: str | None) -> tuple[float, float] | None:
    """Parse ``X,Y`` in metres (finite numbers)."""
    if text is None:
        return None
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise click.BadParameter(f"{text!r} is not X,Y (e.g. 1.0,2.0)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise click.BadParameter(f"{text!r}: X and Y must be finite numbers of metres")
    return x, y


class _ParsedType(click.ParamType):
    """A click type around a parser that raises :class:`click.BadParameter`; tuples/lists pass through."""

    passthrough: tuple[type, ...] = (tuple, list)

    def get_metavar(self, param, ctx=None):
        return self.name  # as written (click would upper-case it: WXH)

    def parse(self, text: str):  # pragma: no cover - overridden
        raise NotImplementedError

    def convert(self, value, param, ctx):
        if value is None or isinstance(value, self.passthrough):
            return value
        try:
            return self.parse(str(value))
        except click.BadParameter as exc:
            self.fail(str(exc.message), param, ctx)


class _SizeType(_ParsedType):
    name = "WxH"

    def parse(self, text):
        return parse_size(text)


class _ResizeType(_ParsedType):
    name = "WxH|Wx"

    def parse(self, text):
        return parse_size(text, width_only=True)


class _XYType(_ParsedType):
    name = "X,Y"

    def parse(self, text):
        return parse_xy(text)


class _CropType(_ParsedType):
    """``centre-third``, ``full`` or width fractions ``X0,X1`` (0 ≤ X0 < X1 ≤ 1): :func:`famcli.features.crop.parse`."""

    name = "centre-third|full|X0,X1"

    def parse(self, text):
        from famcli.infra.errors import ParameterError
        from famcli.features import crop

        try:
            return crop.parse(text, param="crop")
        except ParameterError as exc:
            raise click.BadParameter(str(exc).removeprefix("crop ")) from None


#: The representations a command can name (checked against the registry when a value is parsed).
REPRESENTATION_NAMES = ("raw", "textons", "hsv", "edges")


def _known_representations() -> list[str]:
    from famcli.features.base import representation_names

    return representation_names()


def _check_representation(name: str) -> str:
    known = _known_representations()
    if name not in known:
        raise click.BadParameter(f"unknown representation {name!r} (known: {', '.join(known)})")
    return name


class _RepresentationType(_ParsedType):
    name = "|".join(REPRESENTATION_NAMES)

    def parse(self, text):
        return _check_representation(text.strip())

    def shell_complete(self, ctx, param, incomplete):
        from click.shell_completion import CompletionItem

        return [CompletionItem(n) for n in _known_representations() if n.startswith(incomplete)]


class _RepresentationsType(_ParsedType):
    """A comma-separated list of representation names, each once."""

    name = "NAME[,NAME…]"

    def shell_complete(self, ctx, param, incomplete):
        """The next name of the list: ``raw,te`` → ``raw,textons`` (names already given are not offered)."""
        from click.shell_completion import CompletionItem

        head, _, last = incomplete.rpartition(",")
        given = set(head.split(",")) if head else set()
        prefix = f"{head}," if head else ""
        return [CompletionItem(prefix + n) for n in _known_representations() if n.startswith(last) and n not in given]

    def parse(self, text):
        names = [t.strip() for t in text.split(",") if t.strip()]
        if not names:
            raise click.BadParameter(f"no representation given (known: {', '.join(_known_representations())})")
        for n in names:
            _check_representation(n)
        if len(set(names)) != len(names):
            raise click.BadParameter(f"{text!r} lists a representation twice")
        return names


class _FloatsType(_ParsedType):
    """A comma-separated list of finite numbers, each at least ``minimum`` when given."""

    name = "X[,X…]"

    def __init__(self, what: str, example: str, minimum: float | None = None, metavar: str = "X[,X…]",
                 count: int | None = None, maximum: float | None = None):
        self.what, self.example, self.minimum, self.name, self.count = what, example, minimum, metavar, count
        self.maximum = maximum

    def parse(self, text):
        try:
            values = [float(t) for t in text.split(",") if t.strip()]
        except ValueError:
            raise click.BadParameter(f"{text!r} is not a comma-separated list of {self.what} (e.g. {self.example})") from None
        if not values:
            raise click.BadParameter(f"no {self.what} given (e.g. {self.example})")
        if self.count is not None and len(values) != self.count:
            raise click.BadParameter(f"{text!r}: needs {self.count} {self.what} {self.name}, got {len(values)}")
        for v in values:
            if not math.isfinite(v):
                raise click.BadParameter(f"{text!r}: {v} is not a finite number")
            if self.minimum is not None and v < self.minimum:
                raise click.BadParameter(f"{text!r}: {self.what} must be >= {self.minimum:g}, got {v:g}")
            if self.maximum is not None and v > self.maximum:
                raise click.BadParameter(f"{text!r}: {self.what} must be <= {self.maximum:g}, got {v:g}")
        return values


class _RateType(_ParsedType):
    """A control rate: Hz (positive, finite), ``auto``, ``thesis``, or one per representation ``REP=HZ,…``.

    ``thesis`` is the thesis's 1 / 5 / 20 Hz (:data:`famcli.homing.experiment.THESIS_RATES_HZ`); a
    per-representation value is a mapping name → Hz or ``auto``, as the library takes it.
    """

    name = "HZ|auto|thesis|REP=HZ[,REP=HZ…]"
    passthrough = (float, int, dict)

    @staticmethod
    def _one(text: str, where: str = "") -> float | str:
        if text.strip().lower() == "auto":
            return "auto"
        try:
            rate = float(text)
        except ValueError:
            raise click.BadParameter(f"{where}{text!r} is not a number of Hz or 'auto'") from None
        if not (math.isfinite(rate) and rate > 0):
            raise click.BadParameter(f"{where}{text!r}: the rate must be a positive, finite number of Hz")
        return rate

    def parse(self, text):
        if text.strip().lower() == "thesis":
            from famcli.homing.experiment import THESIS_RATES_HZ

            return dict(THESIS_RATES_HZ)
        if "=" not in text:
            try:
                return self._one(text)
            except click.BadParameter as exc:
                if "is not a number" in str(exc.message):
                    raise click.BadParameter(f"{text!r} is not a number of Hz, 'auto', 'thesis' or REP=HZ,… "
                                             "(e.g. raw=5,textons=1,hsv=20)") from None
                raise
        rates: dict[str, float | str] = {}
        for item in (t for t in text.split(",") if t.strip()):
            name, sep, value = item.partition("=")
            name = name.strip()
            if not sep or not name:
                raise click.BadParameter(f"{item.strip()!r} in {text!r} is not REP=HZ (e.g. raw=5,textons=1,hsv=20)")
            _check_representation(name)
            if name in rates:
                raise click.BadParameter(f"{text!r} gives {name} twice")
            rates[name] = self._one(value, f"{name}=")
        return rates


class _RouteKindsType(_ParsedType):
    """Route kinds, comma-separated, or ``none``."""

    name = "KIND[,KIND…]|none"

    def parse(self, text):
        from famcli.routes import ROUTE_KINDS

        if text.strip().lower() in ("", "none"):
            return ()
        kinds = tuple(k.strip() for k in text.split(",") if k.strip())
        bad = [k for k in kinds if k not in ROUTE_KINDS]
        if bad:
            raise click.BadParameter(f"unknown route kind {bad[0]!r}; choose from {', '.join(ROUTE_KINDS)} (or none)")
        return kinds


# -- shell completion of names (click's shell_complete; docs/terminal.md) --------------------------------

#: The worlds a WORLD argument names besides a dataset folder and panorama-room:NAME (famcli.worlds.WORLD_FORMS).
BUILT_IN_WORLDS = ("photo-room", "sports-hall")


def catalog_names(kinds: Sequence[str] | None = None) -> list[str]:
    """Names of the catalogue's entries (of ``kinds``), then of its collections when ``kinds`` is None."""
    from famcli import catalog

    entries = catalog.entries()
    names = [e["name"] for e in entries if kinds is None or e["kind"] in kinds]
    if kinds is None:
        names += sorted({str(e["collection"]) for e in entries if e.get("collection")} - set(names))
    return names


def complete_catalog(ctx, param, incomplete: str):
    """Catalogue datasets and collections (``datasets fetch NAME``)."""
    from click.shell_completion import CompletionItem

    return [CompletionItem(n) for n in catalog_names() if n.lower().startswith(incomplete.lower())]


def complete_world(ctx, param, incomplete: str):
    """``photo-room``, ``sports-hall``, ``panorama-room:NAME`` of every catalogue panorama, or a dataset folder."""
    from click.shell_completion import CompletionItem

    low = incomplete.lower()
    if low.startswith("panorama-room:"):
        stem = incomplete.partition(":")[2].lower()
        return [CompletionItem(f"panorama-room:{n}") for n in catalog_names(("panorama",)) if n.lower().startswith(stem)]
    words = [*BUILT_IN_WORLDS, "panorama-room:"]
    items = [CompletionItem(w) for w in words if w.startswith(low)]
    return items + [CompletionItem(incomplete, type="dir")]  # or a dataset folder (a recorded world): the shell's


SIZE = _SizeType()
RESIZE = _ResizeType()  # WxH, or Wx: that width, the height keeping the frames' aspect ratio
XY = _XYType()
CROP = _CropType()
REPRESENTATION = _RepresentationType()
REPRESENTATIONS = _RepresentationsType()
#: Largest smoothing span: ten full turns in degrees (a circular span over 360° is refused by the
#: analysis anyway), or every heading of a 0.1° grid in samples (MATLAB's smooth reduces a longer span
#: to the curve's length). Above it a span is a typo (1e308), not a smoothing.
MAX_SPAN = 3600.0
SPANS = _FloatsType("degrees", "0,10,20", minimum=0.0, maximum=MAX_SPAN, metavar="DEG[,DEG…]")
SPEEDS = _FloatsType("relative speeds", "0.8,1,1.2", metavar="X[,X…]")
RATE = _RateType()
ROOM_BOX = _FloatsType("numbers of metres", "-3,3,-2,2,-1.5,1.2", metavar="XMIN,XMAX,YMIN,YMAX,ZMIN,ZMAX", count=6)
ROUTE_KINDS_TYPE = _RouteKindsType()
MEMORIES = ("perfect", "infomax", "mb")

# -- general options -----------------------------------------------------------------------------------


def output_option(help: str, folder: bool = True, stdout: bool = False, **kwargs) -> Callable:
    """``-o/--output``: what the command writes (a folder, or a file with ``folder=False``).

    ``stdout``: the output is a single table, which ``-o -`` writes to standard output (and
    ``/dev/stdout``, ``/dev/null`` … are written through: :func:`famcli.infra.atomic.is_stream`). Elsewhere
    ``-o -`` is refused here, before any work. Otherwise the path is not checked here: the command's
    own check names what is wrong with it (it exists, it is an input, its folder is missing).
    """
    def no_stdout(ctx, param, value):
        if value is not None and str(value) == "-":
            what = "a folder" if folder else "a file that is not a table"
            raise click.BadParameter(f"'-' (standard output) takes a single table; this command writes {what}: "
                                     "give a path", ctx, param)
        return value

    if stdout:
        help = f"{help} '-' writes it to standard output."
    return click.option("-o", "--output", "output", required=True, type=click.Path(path_type=Path, allow_dash=stdout, readable=False),
                        metavar="DIR" if folder else "FILE", help=help, cls=Option,
                        **({} if stdout else {"callback": no_stdout}), **kwargs)


#: ``--json``: the command's table (or summary) as JSON instead of text; one help text in every command.
json_option = click.option(
    "--json", "as_json", is_flag=True, cls=Option,
    help="Give the table or summary as JSON (a table: one object per row, with its CSV's columns): on stdout, "
         "or in -o where the command writes a table.")


overwrite_option = click.option("--overwrite", is_flag=True, help="Replace an existing output.")

# -- run options: famcli's own (-q, -v, --debug), before the command or after it ------------------------

QUIET_HELP = "No progress bars, stage lines or notes on stderr (warnings and errors stay)."
VERBOSE_HELP = "More on stderr: famcli's debug lines; given twice, also other libraries' (Python logging)."


def _quiet_given(ctx: click.Context, param: click.Parameter, value: bool) -> None:
    if value:
        from famcli.infra.progress import set_quiet

        set_quiet(True)


def _verbose_given(ctx: click.Context, param: click.Parameter, value: int) -> None:
    if value:
        from famcli.infra.progress import set_verbosity

        set_verbosity(value)


def run_options() -> list[click.Option]:
    """``-q/--quiet`` and ``-v/--verbose`` for a subcommand: the same as before it (``famcli -q COMMAND``)."""
    return [
        click.Option(["--quiet", "-q"], is_flag=True, envvar="FAMCLI_QUIET", show_envvar=True, expose_value=False,
                     callback=_quiet_given, help=QUIET_HELP),
        click.Option(["--verbose", "-v"], count=True, expose_value=False, callback=_verbose_given, help=VERBOSE_HELP),
    ]


def add_run_options(command: click.Command) -> click.Command:
    """Give ``command`` (a leaf, not a group) the run options, unless it has its own of those names."""
    taken = {opt for p in command.params for opt in getattr(p, "opts", ())}
    for option in run_options():
        if not taken & set(option.opts):
            command.params.append(option)
    return command


#: ``--dask-timeout``'s default (famcli.sweep.DASK_TIMEOUT; a test keeps the two equal).
DASK_TIMEOUT_DEFAULT = "10s"


class _DaskTime(click.ParamType):
    """A Dask time, checked when the command line is parsed (``banana`` and ``-5s`` are usage errors)."""

    name = "TIME"

    def convert(self, value, param, ctx):
        if value == DASK_TIMEOUT_DEFAULT:  # the default needs no check (nor Dask imported, 0.1 s of every run)
            return value
        from famcli.infra.errors import ParameterError
        from famcli.sweep import parse_dask_timeout

        try:
            return parse_dask_timeout(value)
        except ParameterError as exc:
            self.fail(str(exc).replace("`dask_timeout` ", ""), param, ctx)


def dask_options(f: Callable) -> Callable:
    """``--scheduler ADDRESS`` and ``--dask-timeout TIME``: work on an existing Dask cluster (sweep, analyze route)."""
    f = click.option("--dask-timeout", type=_DaskTime(), default=DASK_TIMEOUT_DEFAULT, show_default=True,
                     envvar="FAMCLI_DASK_TIMEOUT", show_envvar=True, metavar="TIME",
                     help="With --scheduler: how long to keep trying to reach it (Dask's times: 10s, 500ms, "
                          "2m; a bare number is seconds).")(f)
    return click.option("--scheduler", default=None, metavar="ADDRESS",
                        help="Run on an existing Dask cluster (e.g. tcp://10.0.0.5:8786) instead of on this machine.")(f)


_BYTE_UNITS = {"": 1, "B": 1, "K": 1e3, "KB": 1e3, "M": 1e6, "MB": 1e6, "G": 1e9, "GB": 1e9, "T": 1e12, "TB": 1e12,
               "KIB": 2**10, "MIB": 2**20, "GIB": 2**30, "TIB": 2**40}


class _ByteSize(click.ParamType):
    """An amount of memory: ``2GB``, ``512MiB``, ``1.5G``, or a bare number of bytes (at least 1 MB)."""

    name = "SIZE"

    def convert(self, value, param, ctx):
        if isinstance(value, int):
            return value
        import re

        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([A-Za-z]*)\s*", str(value))
        unit = m.group(2).upper() if m else ""
        if not m or unit not in _BYTE_UNITS:
            self.fail(f"{value!r} is not an amount of memory (e.g. 2GB, 512MiB)", param, ctx)
        n = float(m.group(1)) * _BYTE_UNITS[unit]
        if not (math.isfinite(n) and n >= 1e6):
            self.fail(f"{value!r} is less than 1 MB", param, ctx)
        return int(n)


BYTE_SIZE = _ByteSize()

#: The file formats of figures (famcli.report.figures.FIGURE_FORMATS; a test keeps the two equal).
FIGURE_FORMATS = ("png", "svg", "pdf")


def figure_options(default_dpi: float = 100) -> Callable:
    """``--figure-format png|svg|pdf`` and ``--dpi N``: how a command writes its figures."""
    def apply(f):
        f = click.option("--dpi", "dpi", type=click.FloatRange(10, 1200), default=default_dpi, show_default=True,
                         cls=Option, help="Resolution of the figures, dots per inch (raster formats; "
                                          "SVG and PDF use it for embedded images).")(f)
        return click.option("--figure-format", "figure_format", type=click.Choice(FIGURE_FORMATS),
                            default="png", show_default=True, cls=Option, library_names=("figure_format",),
                            help="File format of the figures (their names end in it).")(f)
    return apply

jobs_option = click.option("--jobs", "-j", type=click.IntRange(1, None), default=1, show_default=True,
                           help="Parallel workers.", cls=Option, library_names=("n_jobs",))
#: Seeds are what numpy's and scikit-learn's generators take: 0 … 2**32 − 1.
MAX_SEED = 2**32 - 1
seed_option = click.option("--seed", type=click.IntRange(0, MAX_SEED), default=0, show_default=True, cls=Option,
                           library_names=("random_state",),
                           help="Random seed (texton sampling, Infomax weights, routes; runs repeat exactly).")

#: ``--follow-symlinks``: read files that symbolic links in an input folder point to outside it. One name,
#: one help everywhere; without it a link out of the folder is refused (docs/terminal.md, "Paths").
follow_symlinks_option = click.option(
    "--follow-symlinks", "follow_symlinks", is_flag=True, cls=Option,
    help="Read files that symbolic links in the input folder point to outside it (a folder of links into a "
         "larger collection); without it such links are refused. Recorded in run.json.")

# Caps for the rare real need (famcli/infra/limits.py); one name in every command.
max_pixels_option = click.option("--max-pixels", type=click.IntRange(1, None), default=MAX_FRAME_PIXELS, show_default=True,
                                 help="Refuse frames of more pixels (width x height) than this.")
max_frames_option = click.option("--max-frames", type=click.IntRange(1, None), default=MAX_FRAMES, show_default=True,
                                 help="Refuse outputs of more frames than this.")


_RESIZE_HELP = ("Resize frames to WxH pixels, or to width W keeping their aspect ratio (Wx, e.g. 64x) "
                "(INTER_AREA) [default: as they are].")


def size_option(default: str | None = None, help: str = _RESIZE_HELP, width_only: bool | None = None) -> Callable:
    """``--size WxH``: the size of the frames a command writes or sees (``None``: as they are).

    A command that resizes frames it reads (``help`` the default) also takes ``Wx``: (width, None).
    """
    width_only = help is _RESIZE_HELP if width_only is None else width_only
    return click.option("--size", type=RESIZE if width_only else SIZE, default=default, show_default=default is not None, help=help,
                        cls=Option, library_names=("image_size",))


every_option = click.option("--every", type=click.IntRange(1, None), default=1, show_default=True,
                            help="Keep every N-th frame.")
gray_option = click.option("--gray", is_flag=True, help="Write greyscale frames.")
jpeg_option = click.option("--jpeg", is_flag=True, help="Write JPEG frames instead of PNG.")
at_option = click.option("--at", "at", type=XY, default=None, help="Position X,Y of the (single) recording, metres.")
start_heading_option = click.option("--start-heading", "start_heading_deg", type=float, default=0.0, show_default=True,
                                    cls=Option, help="Heading of the first frame of every turn, degrees.")


start_option = click.option("--start", "start_s", type=click.FloatRange(min=0), default=None, cls=Option,
                            help="Skip frames before S seconds from the first frame [default: none skipped].")
end_option = click.option("--end", "end_s", type=click.FloatRange(min=0), default=None, cls=Option,
                          help="Stop at S seconds from the first frame [default: the end].")


def hfov_option(default: float | None = 90.0) -> Callable:
    """``--hfov DEG``: the camera's horizontal field of view."""
    return click.option("--hfov", "hfov_deg", type=click.FloatRange(0, 180, min_open=True, max_open=True),
                        default=default, show_default=default is not None, cls=Option,
                        help="Horizontal field of view of the camera, degrees.")


rotate_option = click.option(
    "--rotate", "rotate_deg", type=click.Choice(["0", "90", "180", "270"]), default="0", show_default=True,
    callback=lambda ctx, param, value: int(value), cls=Option,
    help="Turn every frame clockwise by this many degrees (as it is shown), before --size: for a camera "
         "mounted sideways or upside down.")
flip_option = click.option(
    "--flip", is_flag=True, cls=Option,
    help="Mirror every frame left-right (after --rotate, before --size); for an upside-down mirror use "
         "--rotate 180 --flip.")


room_box_option = click.option(
    "--room-box", "room_box_m", type=ROOM_BOX, default=None, cls=Option, library_names=("room_box_m",),
    help="panorama-room: the room around the panorama's capture point, metres (x ahead of its centre "
         "column, z up; ZMIN is minus the capture height) [default: the catalog entry's].")
capture_height_option = click.option(
    "--capture-height", "capture_height_m", type=click.FloatRange(min=0, min_open=True), default=None, cls=Option,
    library_names=("capture_height_m",),
    help="panorama-room: height of the capture point above the floor, metres [default: the catalog entry's, "
         "or minus the room box's ZMIN].")


def load_world_with_room(spec: str, room_box_m=None, capture_height_m=None):
    """The world of a WORLD argument, with :data:`room_box_option` and :data:`capture_height_option` applied.

    They describe a panorama-room world only: given with another world they are an error naming them.
    """
    from famcli.infra.errors import InputError
    from famcli.worlds import load_world

    options = {k: v for k, v in (("room_box_m", room_box_m), ("capture_height_m", capture_height_m)) if v is not None}
    if options and not spec.strip().lower().startswith("panorama-room"):
        flags = " and ".join(f for f, v in (("--room-box", room_box_m), ("--capture-height", capture_height_m))
                             if v is not None)
        raise InputError(f"{flags} describe a panorama-room world; {spec!r} is not one")
    return load_world(spec, **options)


def _supersample_option(default: int = DEFAULT_SUPERSAMPLE, one: str = "cuts each pixel from the panorama directly (bilinear)"):
    return click.option(
        "--supersample", "supersample", type=click.IntRange(1, MAX_SUPERSAMPLE), default=default,
        show_default=True, cls=Option,
        help="Make each view at N times its width and height and shrink it with area averaging "
             f"(INTER_AREA), as a camera pixel integrates light; 1 {one}.")


supersample_option = _supersample_option()
#: ``datasets render``: the same concept for a rendered frame (default: render it directly).
render_supersample_option = _supersample_option(1, "renders each pixel directly")


def height_option(help_default: str = "the world's camera height") -> Callable:
    """``--height M``: the camera's height above the floor (world z)."""
    return click.option("--height", "height_m", type=float, default=None, cls=Option, library_names=("z_m",),
                        help=f"Camera height (world z), metres [default: {help_default}].")


#: Longest route, metres: 100 km, far beyond any world famcli renders or records (1e308 is a typo that
#: the route's sampling would try to allocate).
MAX_ROUTE_LENGTH_M = 1e5


def route_length_option(help_default: str) -> Callable:
    return click.option("--route-length-m", "route_length_m",
                        type=click.FloatRange(min=0, max=MAX_ROUTE_LENGTH_M, min_open=True),
                        default=None, cls=Option, library_names=("length_m",),
                        help=f"Route length, metres [default: {help_default}].")


def top_k_option(default: int | None, use: str) -> Callable:
    """``--top-k K``: the K best-matching stored views of each frame; ``use`` says what the command does with them."""
    return click.option("--top-k", "top_k", type=click.IntRange(1, None), default=default,
                        show_default=default is not None, cls=Option, library_names=("top_k",),
                        help=f"The K best-matching stored views of each frame; {use}.")


def step_option(default: float | None = 5.0) -> Callable:
    """``--step DEG``: the heading step of a turn on the spot (``None``: inferred from the dataset read)."""
    help = "Heading step, degrees (headings 0, step, … < 360)."
    if default is None:
        help += (" [default: inferred from the dataset: 5, or the spacing of its turns' frames where coarser, "
                 "e.g. 10 for views cut at 10°]")
    return click.option("--step", "step_deg", type=click.FloatRange(0, 360, min_open=True), default=default,
                        show_default=default is not None, cls=Option, help=help)


# -- the familiarity model: representation, crop, memory ---------------------------------------------

_REPRESENTATIONS_HELP = "Representations to compare, comma-separated (raw, textons, hsv, edges)."


def representation_option(**kwargs) -> Callable:
    return click.option("--representation", "representation", type=REPRESENTATION, required=True, cls=Option,
                        help="How frames become vectors (raw, textons, hsv, edges).", **kwargs)


def representations_option(default: str = "raw,textons,hsv") -> Callable:
    return click.option("--representations", "representations", type=REPRESENTATIONS, default=default,
                        show_default=True, cls=Option, help=_REPRESENTATIONS_HELP)


class _MemoryChoice(click.Choice):
    """The memory kinds famcli knows when a value is parsed: the built-ins and the plugins (famcli.infra.plugins)."""

    def __init__(self, both: bool):
        self._both = both
        super().__init__(MEMORIES)

    @property
    def choices(self) -> tuple[str, ...]:
        from famcli.memory.base import memory_kinds

        built_in = [m for m in MEMORIES if m in memory_kinds()]
        return (*built_in, *sorted(set(memory_kinds()) - set(MEMORIES)), *(("both",) if self._both else ()))

    @choices.setter
    def choices(self, value) -> None:  # click.Choice's __init__ sets it; the registry decides
        pass


def memory_option(both: bool = False) -> Callable:
    """``--memory``: perfect memory, Infomax, the mushroom body or a plugin's memory (``both``: run perfect and
    Infomax, where a command compares them)."""
    return click.option("--memory", "memory", type=_MemoryChoice(both), default="perfect", show_default=True,
                        cls=Option,
                        help="Familiarity memory: perfect (every view stored, −SSD, thesis eq. 1), infomax "
                             "(thesis eqs. 2–4) or mb (the mushroom body of Ardin et al. 2016)"
                             + ("; both runs perfect and infomax." if both else "."))


# The defaults are famcli.model's policy (INFOMAX_RAW_SIZE, FRAME_SIZE and the crop rule).
raw_size_option = click.option(
    "--raw-size", "raw_size", type=RESIZE, default=None, cls=Option, library_names=("size",),
    help="Raw pixels: resize each view to WxH, or to width W keeping its aspect ratio (Wx) [default: 16x12 with "
         "Infomax, 36x10 with mb (Ardin et al. 2016), else 64x36 (cropped: its columns of it)].")
edges_size_option = click.option(
    "--edges-size", "edges_size", type=RESIZE, default=None, cls=Option,
    help="Edges: resize each view to WxH, or to width W keeping its aspect ratio (Wx) [default: 64x36 (cropped: its "
         "columns of it)].")


normalise_option = click.option(
    "--normalise", "normalise", type=click.Choice(["none", "zscore", "clahe"]), default="none", show_default=True,
    cls=Option,
    help="Raw and edges: per-image normalisation of each vector after resize and crop; zscore subtracts the mean and "
         "divides by the s.d. (invariant to brightness a*I+b; a constant image gives zeros); clahe (raw only) "
         "equalises the resized image by CLAHE (clip limit 2, 8x8 tiles). Recorded in the memory.")


def textons_option(role: str = "default: train one on the dataset") -> Callable:
    """``--textons DICT.npz``: a texton dictionary file (``role`` says what happens without one)."""
    return click.option("--textons", "textons", type=InputPath(dir_okay=False), default=None,
                        cls=Option, library_names=("dictionary",),
                        help=f"Texton dictionary (.npz from famcli train-textons); {role}.")


n_textons_option = click.option("--n-textons", "n_textons", type=click.IntRange(1, None), default=50,
                                show_default=True, cls=Option, help="Number of textons K (k-means clusters).")
patches_per_image_option = click.option(
    "--patches-per-image", "patches_per_image", type=click.IntRange(1, MAX_FRAME_PIXELS), default=None, cls=Option,
    help="Textons: encode a seeded random sample of N patches per frame [default: all patches].")


def crop_option(default: str | None = None) -> Callable:
    return click.option("--crop", "crop", type=CROP, default=default, show_default=default is not None, cls=Option,
                        help="Stored part of each view: centre-third (thesis), full, or width fractions X0,X1.")


#: Infomax's caps: the thesis uses 200 units and 500 epochs; a hundred or a thousand times that is a
#: typo (the weights alone of 10**7 units over 2304 inputs would take 184 GB; 10**20 epochs never end).
MAX_INFOMAX_UNITS = 100_000
MAX_INFOMAX_EPOCHS = 1_000_000
infomax_units_option = click.option("--infomax-units", "infomax_units", type=click.IntRange(1, MAX_INFOMAX_UNITS),
                                    default=200, show_default=True, cls=Option, library_names=("n_novelty", "n_units"),
                                    help="Infomax: novelty units M.")
infomax_epochs_option = click.option("--infomax-epochs", "infomax_epochs", type=click.IntRange(1, MAX_INFOMAX_EPOCHS),
                                     default=500, show_default=True, cls=Option, library_names=("epochs",),
                                     help="Infomax: presentations of each training vector.")
learning_rate_option = click.option("--learning-rate", "learning_rate", type=click.FloatRange(min=0, min_open=True),
                                    default=1e-3, show_default=True, cls=Option, help="Infomax: learning rate η.")


infomax_init_option = click.option(
    "--infomax-init", "infomax_init", type=click.Choice(["thesis", "baddeley"]), default="thesis", show_default=True,
    cls=Option, library_names=("init",),
    help="Infomax: weight initialisation, U(-0.5, 0.5) then normalised: thesis (per-unit weight sums of mean 0 and "
         "s.d. 1 across the units, ch. 5) or baddeley (each unit's weights z-scored, Baddeley et al. 2012: "
         "weights sqrt(N) times larger).")
infomax_standardise_option = click.option(
    "--infomax-standardise", "infomax_standardise", type=click.Choice(["global", "none"]), default="global",
    show_default=True, cls=Option, library_names=("standardize",),
    callback=lambda ctx, param, value: value == "global",
    help="Infomax: input standardisation: global (one mean and one s.d. over all training values, kept for "
         "scoring; with it Infomax homes about as well as the perfect memory, as the thesis reports) or none "
         "(vectors as encoded; the thesis names no standardisation). Recorded in the memory.")


def infomax_options(f: Callable) -> Callable:
    """``--infomax-units``, ``--infomax-epochs``, ``--learning-rate``, ``--infomax-init`` and ``--infomax-standardise``.

    ``--infomax-standardise`` arrives as the library's ``standardize`` (True for global).
    """
    return infomax_units_option(infomax_epochs_option(learning_rate_option(
        infomax_init_option(infomax_standardise_option(f)))))


def infomax_memory_params(infomax_units: int, infomax_epochs: int, learning_rate: float, infomax_init: str,
                          infomax_standardise: bool) -> dict[str, Any]:
    """The Infomax memory's library parameters from the values of :func:`infomax_options`."""
    return {"n_novelty": infomax_units, "epochs": infomax_epochs, "learning_rate": learning_rate,
            "init": infomax_init, "standardize": bool(infomax_standardise)}


#: The mushroom body's caps: 20,000 KCs in the paper; a thousand times that is a typo (its wiring alone of 10
#: inputs each would take 800 MB).
MAX_MB_KCS = 2_000_000
_MB_OPTIONS = {  # CLI name → library name
    "mb_kcs": "n_kcs", "mb_inputs_per_kc": "inputs_per_kc", "mb_active_fraction": "active_fraction",
    "mb_coding": "coding", "mb_depression": "depression",
}


def mb_options(f: Callable) -> Callable:
    """``--mb-kcs``, ``--mb-inputs-per-kc``, ``--mb-active-fraction``, ``--mb-coding`` and ``--mb-depression``,
    which reach the command as one ``mb_params`` mapping of the library's names (famcli.memory.MushroomBody)."""
    @functools.wraps(f)
    def run(*args, **kwargs):
        kwargs["mb_params"] = {library: kwargs.pop(cli) for cli, library in _MB_OPTIONS.items()}
        return f(*args, **kwargs)

    fraction = click.FloatRange(0, 1, min_open=True)
    for option in reversed([
        click.option("--mb-kcs", "mb_kcs", type=click.IntRange(1, MAX_MB_KCS), default=20000, show_default=True,
                     cls=Option, library_names=("n_kcs",), help="mb: Kenyon cells (Ardin et al. 2016: 20,000)."),
        click.option("--mb-inputs-per-kc", "mb_inputs_per_kc", type=click.IntRange(1, None), default=10,
                     show_default=True, cls=Option, library_names=("inputs_per_kc",),
                     help="mb: inputs each Kenyon cell sums, drawn at random from --seed (the paper: 10)."),
        click.option("--mb-active-fraction", "mb_active_fraction", type=fraction, default=0.01, show_default=True,
                     cls=Option, library_names=("active_fraction",),
                     help="mb: the fraction of Kenyon cells a view activates (the paper: about 1 %)."),
        click.option("--mb-coding", "mb_coding", type=click.Choice(["threshold", "top-k"]), default="threshold",
                     show_default=True, cls=Option, library_names=("coding",),
                     help="mb: sparse coding: threshold (the paper's: one threshold, set at training so that the "
                          "active fraction of the training activations exceed it) or top-k (each view's most "
                          "active Kenyon cells)."),
        click.option("--mb-depression", "mb_depression", type=fraction, default=1.0, show_default=True,
                     cls=Option, library_names=("depression",),
                     help="mb: the fraction by which a training view lowers the output weights of the Kenyon "
                          "cells it activates (1: to 0, the paper's one-shot learning)."),
    ]):
        run = option(run)
    return run


def memory_params_for(memory: str, infomax_params: dict[str, Any], mb_params: dict[str, Any]) -> dict[str, Any]:
    """The library parameters of the memory ``memory`` from the commands' Infomax and mb options."""
    return {"infomax": infomax_params, "mb": mb_params}.get(memory, {})


_NO_CROP = object()


def model_options(many: bool = True, both: bool = False, crop: Any = _NO_CROP, edges: bool = True,
                  textons_role: str = "default: train one on the dataset") -> Callable:
    """The options of a familiarity model (representation, crop, memory), for every command that builds one.

    Parameters
    ----------
    many : bool
        ``--representations`` (a list to compare) rather than ``--representation`` (one).
    both : bool
        ``--memory both`` runs each memory.
    crop : str or None
        The default of ``--crop`` (the stored part of each view); left out, the command has no crop.
    edges : bool
        Whether the command takes ``--edges-size``.
    textons_role : str
        What the command does without ``--textons``.
    """
    options = [representations_option() if many else representation_option(), memory_option(both)]
    if crop is not _NO_CROP:
        options.append(crop_option(crop))
    options.append(raw_size_option)
    if edges:
        options.append(edges_size_option)
    options.append(normalise_option)
    options += [textons_option(textons_role), patches_per_image_option, infomax_options, mb_options, seed_option]

    def decorate(f: Callable) -> Callable:
        for option in reversed(options):
            f = option(f)
        return f

    return decorate


# -- smoothing of familiarity curves (famcli.analysis.rotation.smooth_curves) ------------------------
# The span's unit follows the reading: degrees for circular, samples (headings) for matlab.

smoothing_option = click.option(
    "--smoothing", type=click.Choice(["circular", "matlab"]), default="circular", show_default=True, cls=Option,
    help="Smoothing reading: circular (moving average that wraps round the turn, span in degrees) or matlab "
         "(MATLAB smooth(y, span) on the 0…360° array, span in samples; the thesis's Figs. 10–12).")
smoothing_spans_option = click.option(
    "--smoothing-spans", type=SPANS, default="0,10,20,30,40,50,60,70,80,90", show_default=True, cls=Option,
    library_names=("span_deg", "span_samples", "smoothing_spans"),
    help="Moving-average spans for the smoothing sweep (Fig. 10), in the unit of --smoothing: degrees for "
         "circular, samples (headings) for matlab; 0 is no smoothing.")
tie_tolerance_option = click.option(
    "--tie-tolerance", type=click.FloatRange(0, None), default=0.0, show_default=True, cls=Option,
    library_names=("tie_tolerance",),
    help="A rise smaller than T x (max - min of the curve) above the lowest value reached does not end a basin "
         "of attraction (0: the thesis's rule).")
