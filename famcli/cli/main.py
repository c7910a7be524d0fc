"""``famcli`` entry point: global options and the single-line error contract."""

from __future__ import annotations

import gc
import os
import signal
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

import click

import famcli
from famcli.cli.lazy import LazyGroup, map_parameter_errors, require_finite_floats
from famcli.infra.errors import FamcliError, InputError
from famcli.cli.options import QUIET_HELP, VERBOSE_HELP
from famcli.infra.progress import close_bars, set_quiet, set_verbosity

__all__ = ["cli", "main", "EXIT_USER", "EXIT_USAGE", "EXIT_INTERNAL", "report_where"]

#: Exit statuses (docs/troubleshooting.md): 0 done; 1 the user's data, files or disk; 2 a command-line
#: mistake caught by the option parser; 3 a bug in famcli; 130 / 143 after SIGINT / SIGTERM.
EXIT_USER, EXIT_USAGE, EXIT_INTERNAL = 1, 2, 3


def report_where() -> str:
    """Where to report a bug: the package's issue-tracker URL when its metadata has one."""
    from importlib import metadata

    try:
        urls = metadata.metadata("famcli").get_all("Project-URL") or []
    except metadata.PackageNotFoundError:
        urls = []
    for entry in urls:
        label, _, url = entry.partition(",")
        if any(word in label.lower() for word in ("issue", "bug", "tracker")):
            return url.strip()
    return "the famcli maintainers (docs/troubleshooting.md, \"Reporting a bug\")"

# Command modules are imported on use, so that ``famcli --help`` stays fast.
_COMMANDS = {
    "extract": ("famcli.cli.extract", "extract"),
    "datasets": ("famcli.cli.datasets", "datasets"),
    "train-textons": ("famcli.cli.textons", "train_textons"),
    "build-memory": ("famcli.cli.memory", "build_memory"),
    "score": ("famcli.cli.memory", "score"),
    "analyze": ("famcli.cli.analyze", "analyze"),
    "simulate": ("famcli.cli.simulate", "simulate"),
    "sweep": ("famcli.cli.sweep", "sweep"),
    "doctor": ("famcli.cli.doctor", "doctor"),
    "export": ("famcli.cli.export", "export"),
}


@click.group(cls=LazyGroup, subcommands=_COMMANDS, context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(famcli.__version__, prog_name="famcli")
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
@click.option("--quiet", "-q", is_flag=True, envvar="FAMCLI_QUIET", show_envvar=True, help=QUIET_HELP)
@click.option("--verbose", "-v", count=True, help=VERBOSE_HELP)
@click.option("--threads", type=click.IntRange(1, None), default=None,
              help="Threads of every pool (BLAS, OpenMP, OpenCV, famcli's; --jobs workers share them). "
                   "Default: $FAMCLI_THREADS, else each pool's own (docs/performance.md).")
@click.pass_context
def cli(ctx: click.Context, debug: bool, quiet: bool, verbose: int, threads: int | None) -> None:
    """Scene-familiarity visual homing on real imagery (van Dalen 2016; Baddeley et al. 2012).

    \b
    Typical session:
      famcli extract video turns/*.mp4 -o arena --rotation --placements placements.csv
      famcli train-textons arena -o textons.npz
      famcli analyze rotation arena -o rotation --textons textons.npz
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
    set_quiet(quiet)
    set_verbosity(verbose)
    if threads is not None:
        from famcli.infra.threads import set_threads

        set_threads(threads, "--threads")


def _threads_from_environment() -> None:
    """The thread policy of ``$FAMCLI_THREADS``, read once per process (a worker of ``--jobs`` keeps its share)."""
    from famcli.infra.threads import THREADS_ENV, set_threads

    value = os.environ.get(THREADS_ENV, "").strip()
    if not value:
        return
    if not (value.isdigit() and int(value) >= 1):
        raise InputError(f"${THREADS_ENV} must be a whole number of threads, at least 1, got {value!r}")
    set_threads(int(value), f"${THREADS_ENV}")


def _wants_debug(argv: list[str], command: click.Command) -> bool:
    if not isinstance(command, click.Group):
        return "--debug" in argv
    for a in argv:
        if a == "--debug":
            return True
        if not a.startswith("-"):
            return False  # global options come before the first command name
    return False


# -- signals and the user's environment: SIGTERM cleans up as Ctrl-C does; a full disk is not a bug ----------


class _Terminated(BaseException):
    """Raised in the main thread on SIGTERM; a BaseException, so only cleanup code (``finally``) sees it."""


_signalled: list[int] = []  # the signal that stopped this run, if any


def _stop_on(exc_type: type[BaseException]):
    def handler(signum, frame):
        # A second signal must not cut the cleanup of temporary outputs short.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        _signalled.append(signum)
        raise exc_type()
    return handler


def _exit_if_signalled() -> None:
    """A signal raised inside library code may surface as another exception (joblib, threads): still 'aborted'."""
    if _signalled:
        _echo_error("aborted")
        sys.exit(128 + _signalled[0])


def _quiet_after_a_signal(previous_hook):
    """A ``threading.excepthook`` that drops what pools' threads raise while a signal tears them down.

    On SIGTERM/SIGINT the main thread unwinds and joblib's worker pool shuts down under its own manager thread,
    which can fail mid-hand-off (loky: ``KeyError`` of a work item already cancelled) and print a traceback
    after the one ``Error: aborted`` line. Only then is it dropped; a thread that fails in a run no signal
    stopped is a bug and keeps Python's report.
    """
    def hook(args) -> None:
        if not _signalled:
            previous_hook(args)
    return hook


def _install_signal_handlers() -> dict:
    """SIGTERM raises _Terminated, SIGINT KeyboardInterrupt (unless ignored); returns the handlers replaced."""
    previous = {}
    try:
        previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _stop_on(_Terminated))
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous[signal.SIGINT] = signal.signal(signal.SIGINT, _stop_on(KeyboardInterrupt))
    except ValueError:  # not the main thread (main() called from a library user's thread)
        pass
    return previous


def _restore_signal_handlers(previous: dict) -> None:
    for signum, handler in previous.items():
        signal.signal(signum, handler)


def _environment_message(exc: OSError) -> str | None:
    """``<path>: <cause>`` for a full disk, read-only file system or missing permission, else None."""
    from famcli.infra.atomic import os_error_cause

    cause = os_error_cause(exc)
    if cause is None:
        return None
    return f"{exc.filename}: {cause}" if exc.filename else f"{cause} ({exc.strerror})"


def _echo_error(message: str) -> None:
    close_bars()  # a bar left open by the failed step would share the error's line
    click.echo(f"Error: {message}", err=True)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A Python warning a library raised (numpy's RuntimeWarning, …) as one ``Warning:`` line, without the source
    path and code line Python prints (``famcli --debug`` keeps Python's own format)."""
    from famcli.infra.progress import warn_once

    text = str(message).strip().splitlines()[0] if str(message).strip() else category.__name__
    key: tuple = ("python-warning", text)
    if issubclass(category, RuntimeWarning) and ("encountered" in text or "divide" in text):
        key = ("numpy-floating-point",)  # one cause shows up in many operations: said once
        text = (f"a computation overflowed or gave NaN (numpy: {text}): the inputs may hold extreme values; "
                "famcli --debug shows where")
    warn_once(key, text)


def _use_agg_backend() -> None:
    """The CLI only writes figures to files: matplotlib's Agg backend, chosen here (the library never chooses one)."""
    if "matplotlib" in sys.modules:
        import matplotlib

        matplotlib.use("Agg")
    else:  # cheaper than importing matplotlib for a command that draws nothing
        os.environ["MPLBACKEND"] = "Agg"
        _writable_matplotlib_dir()


def _creatable(folder: Path) -> bool:
    """Whether ``folder`` is a writable folder or could be made as one, judged without making it (no side effect
    on the user's home for a command that draws nothing): its nearest existing ancestor is a writable folder."""
    for candidate in (folder, *folder.parents):
        if candidate.exists():
            if not candidate.is_dir():
                return False
            try:
                read_only = bool(os.statvfs(candidate).f_flag & os.ST_RDONLY)  # root's os.access ignores this
            except OSError:
                read_only = False
            return not read_only and os.access(candidate, os.W_OK | os.X_OK)
    return False


def _writable_matplotlib_dir() -> None:
    """Give matplotlib a temporary config/cache folder when its default one cannot be written (HOME read-only):
    otherwise it says so in two lines on every run that draws a figure. Removed when famcli exits."""
    if os.environ.get("MPLCONFIGDIR") or not sys.platform.startswith("linux"):
        return
    home = Path.home()
    defaults = [Path(os.environ.get("XDG_CONFIG_HOME") or home / ".config") / "matplotlib",
                Path(os.environ.get("XDG_CACHE_HOME") or home / ".cache") / "matplotlib"]
    if all(_creatable(d) for d in defaults):
        return
    import atexit
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="famcli-matplotlib-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    os.environ["MPLCONFIGDIR"] = folder


def _printed_on_stdout(text: str | None = None) -> None:
    """Print ``text`` through famcli/cli/output.py (or check what click printed): a closed or full stdout is one
    ``Error:`` line and exit 1, not a silent success or a traceback (``famcli --help >&-``, ``famcli > /dev/full``)."""
    from famcli.cli.output import check_stdout, echo_text

    try:
        if text is None:
            check_stdout()
        else:
            echo_text(text)
    except FamcliError as error:
        _echo_error(str(error))
        sys.exit(error.exit_code)


def main(argv: list[str] | None = None, command: click.Command | None = None, prog_name: str = "famcli") -> None:
    """Run the CLI (or another click ``command``); user errors become one ``Error: …`` line and exit status 1."""
    argv = list(sys.argv[1:] if argv is None else argv)
    _use_agg_backend()
    # A command outside the group (python -m famcli.reproduce) gets what the group gives its own.
    command = cli if command is None else map_parameter_errors(require_finite_floats(command))
    debug = _wants_debug(argv, command)
    _signalled.clear()
    previous_handlers = _install_signal_handlers()
    import threading
    import warnings

    previous_thread_hook = threading.excepthook
    if not debug:
        threading.excepthook = _quiet_after_a_signal(previous_thread_hook)

    previous_showwarning = warnings.showwarning
    if not debug:
        warnings.showwarning = _show_warning
    try:
        _threads_from_environment()
        rc = command.main(args=argv, prog_name=prog_name, standalone_mode=False)
        if isinstance(rc, int) and rc:
            sys.exit(rc)
        if isinstance(rc, int):  # click's own exit 0 after --help, --version: printed to nowhere if stdout is closed
            _printed_on_stdout()
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.exceptions.NoArgsIsHelpError as exc:  # a bare group (famcli, famcli datasets): its help, as --help
        _printed_on_stdout(exc.ctx.get_help())
        sys.exit(0)
    except click.exceptions.Abort:
        _exit_if_signalled()
        _echo_error("aborted")
        sys.exit(130)
    except click.ClickException as exc:
        _exit_if_signalled()
        if debug:
            raise
        if isinstance(exc, click.UsageError) and exc.ctx is not None:
            click.echo(exc.ctx.get_usage(), err=True)
        _echo_error(exc.format_message())
        sys.exit(EXIT_USAGE if isinstance(exc, click.UsageError) else EXIT_USER)
    except FamcliError as exc:
        _exit_if_signalled()
        if debug:
            raise
        _echo_error(str(exc))
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        _echo_error("interrupted")
        sys.exit(130)
    except _Terminated:
        _echo_error("aborted")
        sys.exit(143)
    except Exception as exc:  # an internal bug: still one line, with a pointer to --debug
        _exit_if_signalled()
        if debug:
            raise
        if isinstance(exc, OSError) and _environment_message(exc):  # the user's disk or permissions, not a bug
            _echo_error(_environment_message(exc))
            sys.exit(EXIT_USER)
        from famcli.infra.limits import out_of_memory_message

        oom = out_of_memory_message(exc)  # the user's sizes against the machine's (or job's) memory, not a bug
        if oom is not None:
            _echo_error(oom)
            sys.exit(EXIT_USER)
        where = traceback.extract_tb(exc.__traceback__)[-1]
        _echo_error(f"internal error {type(exc).__name__}: {exc} (at {where.filename.rsplit('/', 1)[-1]}:{where.lineno}; "
                    "run with --debug for the traceback)")
        click.echo(f"This is a bug in famcli {famcli.__version__}. Please report it to {report_where()} with the "
                   f"command line, `famcli doctor` and the traceback that `{prog_name} --debug …` prints.", err=True)
        sys.exit(EXIT_INTERNAL)
    finally:
        warnings.showwarning = previous_showwarning
        _restore_signal_handlers(previous_handlers)
        if not _signalled:  # after a signal the pool's threads may still fail while the process exits
            threading.excepthook = previous_thread_hook


def run_as_program(entry: Callable[[], None] = main) -> None:
    """Run ``entry`` (:func:`main` by default) as a process's whole program: the ``famcli`` script and the
    modules' ``python -m``. The same run, then an exit without the interpreter's last garbage collection."""
    try:
        entry()
    finally:
        # At exit CPython collects every tracked object of numpy, pandas, matplotlib and OpenCV: up to 0.19 s of
        # a short command (analyze rotation, docs/testing.md). Frozen, they are skipped; the outputs are already
        # whole and closed, and the atexit handlers (temporary folders, worker pools) still run. Not in main:
        # tests call it in-process.
        gc.freeze()


if __name__ == "__main__":
    run_as_program()
