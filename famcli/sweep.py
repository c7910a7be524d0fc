"""Parameter sweeps: run a famcli command over a grid of options, collect one table.

Every grid point is an independent run of an ordinary famcli command (an
analysis or a homing simulation) writing its own output folder; the sweep then
stacks each run's ``table.csv`` with the point's parameters as leading columns.
Points run locally in worker processes (joblib, ``jobs``) or on an existing Dask
cluster (``scheduler`` address, dask.distributed). On a cluster the workers must
see the same file system paths as the client (inputs and the output folder).

What runs one command line is handed in (``runner``: the CLI's
:func:`famcli.cli.runner.run_command`), so this module does not depend on the CLI.
"""

from __future__ import annotations

import csv
import itertools
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from famcli.infra.atomic import atomic_dir, check_output
from famcli.infra.errors import FamcliError, InputError, ParameterError
from famcli.infra.limits import worker_count
from famcli.infra.progress import progress
from famcli.infra.provenance import write_run_json
from famcli.report.tables import markdown_table

#: Runs one famcli command line (``["analyze", "rotation", DS, "-o", OUT]``); raises FamcliError on a user error.
Runner = Callable[[Sequence[str]], None]

__all__ = ["SweepPoint", "parse_grid", "grid_points", "run_point", "run_sweep", "parse_dask_timeout", "dask_client"]


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: its number, its option values, and the command line it runs."""

    number: int
    params: tuple[tuple[str, str], ...]
    argv: tuple[str, ...]

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.params) or "(no parameters)"


#: How long a sweep keeps trying to reach a Dask scheduler (``$FAMCLI_DASK_TIMEOUT`` overrides it).
DASK_TIMEOUT = "10s"
#: Grid names a sweep refuses: each run's output folder is the sweep's to choose.
_OUTPUT_NAMES = ("o", "output", "out")


def parse_dask_timeout(text: str | float) -> str | float:
    """A Dask time (``10s``, ``500ms``, ``2m``; a bare number is seconds) checked as Dask reads it.

    Returns ``text`` as given, once Dask has read it (unchecked where Dask is not installed: no scheduler
    can be reached then anyway). Raises :class:`ParameterError` for ``dask_timeout`` when it is not a
    positive, finite time (``banana``, ``-5s``; Dask writes minutes ``m``, not ``min``).
    """
    try:
        from dask.utils import parse_timedelta
    except ImportError:
        return text
    try:
        seconds = float(parse_timedelta(text, default="seconds"))
    except (KeyError, ValueError, TypeError, OverflowError):
        raise ParameterError("dask_timeout", f"`dask_timeout` {text!r} is not a time (e.g. 10s, 500ms, 2m)") from None
    if not (seconds > 0 and seconds < float("inf")):
        raise ParameterError("dask_timeout", f"`dask_timeout` must be a positive time (e.g. 10s), got {text!r}")
    return text


def parse_grid(specs: Sequence[str]) -> list[tuple[str, list[str]]]:
    """Parse ``NAME=V1,V2,…`` specs into (option name, values); values keep their text.

    A value that itself holds commas (``--smoothing-spans 0,10``) is written with
    ``;`` between grid values: ``smoothing-spans=0,10;0,20``.
    """
    grid = []
    for spec in specs:
        name, sep, values = spec.partition("=")
        name = name.strip().lstrip("-")
        if not sep or not name or not values.strip():
            raise ParameterError("params", f"params {spec!r} is not NAME=V1,V2,… (e.g. raw-size=32x18,64x36)")
        splitter = ";" if ";" in values else ","
        vals = [v.strip() for v in values.split(splitter) if v.strip()]
        if any(n == name for n, _ in grid):
            raise ParameterError("params", f"params {name} is given twice")
        if name in _OUTPUT_NAMES:  # it would be overridden by the run's own folder, silently
            raise ParameterError("params", f"params {spec!r}: each run's output folder is chosen by the sweep "
                                           "(OUT/runs/NNN, inside the sweep's `output`)")
        grid.append((name, vals))
    return grid


def grid_points(command: Sequence[str], grid: list[tuple[str, list[str]]]) -> list[SweepPoint]:
    """The Cartesian product of the grid, each point as a command line (without ``-o``)."""
    names = [n for n, _ in grid]
    points = []
    for k, values in enumerate(itertools.product(*[v for _, v in grid])):
        argv = list(command)
        for name, value in zip(names, values):
            argv += [f"--{name}", value]
        points.append(SweepPoint(k, tuple(zip(names, values)), tuple(argv)))
    return points


def run_point(runner: Runner, argv: Sequence[str], out_dir: str) -> dict:
    """Run one famcli command line writing to ``out_dir``; returns its table rows or its error.

    Runs in a worker process (local or on a Dask worker) and never raises for a
    user error: the message comes back instead. A command that wrote no
    ``table.csv`` comes back as ``{"no_table": what it wrote instead}``.
    """
    from famcli.infra.progress import is_quiet, set_quiet

    was_quiet = is_quiet()
    t0 = time.perf_counter()
    try:
        # --quiet: the sweep shows one bar for all points, and a point's notes would name its temporary folder
        runner(["--quiet", *argv, "-o", out_dir])
    except FamcliError as exc:
        return {"error": str(exc)}
    except Exception as exc:  # famcli's own bug in one point: reported with the others
        return {"error": f"internal error {type(exc).__name__}: {exc}"}
    finally:
        set_quiet(was_quiet)  # joblib may run points in this process
    table = Path(out_dir) / "table.csv"
    if not table.is_file():
        return {"no_table": _what_was_written(Path(out_dir))}
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {"rows": rows, "seconds": time.perf_counter() - t0}


def _what_was_written(out: Path) -> str:
    """What a point wrote instead of a folder with table.csv, in words that name no temporary path."""
    if out.is_dir():
        names = sorted(p.name for p in out.iterdir())
        shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
        return f"a folder holding {shown}" if names else "an empty folder"
    if out.exists():
        return "a file, not a folder"
    siblings = sorted(p.name for p in out.parent.glob(out.name + ".*"))  # e.g. a memory file 000.npz
    return f"the file {siblings[0]}" if siblings else "nothing"


def _run_local(runner: Runner, points: list[SweepPoint], runs_dir: Path, jobs: int) -> list[dict]:
    from joblib import Parallel, delayed

    from famcli.infra.threads import parallel_threads

    calls = (delayed(run_point)(runner, list(p.argv), str(runs_dir / f"{p.number:03d}")) for p in points)
    bar = progress(total=len(points), desc="sweep", unit="run")
    results = []
    workers = worker_count(jobs, len(points))
    try:
        with parallel_threads(workers):
            done = Parallel(n_jobs=workers, return_as="generator")(calls)
        for res in done:
            results.append(res)
            bar.update(1)
    finally:
        bar.close()  # also on a signal, so that "Error: …" starts a line of its own
    return results


def dask_client(scheduler: str, timeout: str | None = None):
    """A ``distributed.Client`` of the scheduler at ``scheduler``, trying for ``timeout`` (default
    ``$FAMCLI_DASK_TIMEOUT`` or :data:`DASK_TIMEOUT`).

    Raises :class:`ParameterError` (``scheduler``) without dask.distributed, :class:`InputError` when the
    scheduler cannot be reached in time.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("scheduler", "scheduler: a Dask cluster needs dask.distributed: "
                                          "pip install 'famcli[dask]'") from None
    try:
        timeout = parse_dask_timeout(timeout or os.environ.get("FAMCLI_DASK_TIMEOUT") or DASK_TIMEOUT)
        return Client(scheduler, timeout=timeout)  # connection retries until then
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


def _run_dask(runner: Runner, points: list[SweepPoint], runs_dir: Path, scheduler: str,
              timeout: str | None = None) -> list[dict]:
    client = dask_client(scheduler, timeout)
    from distributed import as_completed

    try:
        futures = [client.submit(run_point, runner, list(p.argv), str(runs_dir / f"{p.number:03d}"), key=f"famcli-sweep-{os.getpid()}-{p.number}", pure=False)
                   for p in points]
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[dict | None] = [None] * len(points)
        bar = progress(total=len(points), desc="sweep (dask)", unit="run")
        try:
            for fut in as_completed(futures):
                results[index[fut.key]] = fut.result()
                bar.update(1)
        finally:
            bar.close()
        return [r if r is not None else {"error": "lost"} for r in results]
    finally:
        client.close()


def _leading_command_words(command: Sequence[str]) -> int:
    """Without the CLI's word: the leading words that are neither options nor existing paths (at most 2)."""
    n = 0
    while n < min(2, len(command)) and not command[n].startswith("-") and not Path(command[n]).exists():
        n += 1
    return max(n, 1)


def run_sweep(
    command: Sequence[str],
    grid_specs: Sequence[str],
    out: os.PathLike | str,
    runner: Runner,
    jobs: int = 1,
    scheduler: str | None = None,
    overwrite: bool = False,
    dask_timeout: str | None = None,
    command_words: int | None = None,
) -> Path:
    """Run ``famcli COMMAND`` at every grid point and write OUT/table.csv, table.md, runs/, run.json.

    ``dask_timeout`` (with ``scheduler``): how long to keep trying to reach it, as Dask writes times
    (``10s``, ``1min``); default ``$FAMCLI_DASK_TIMEOUT``, else :data:`DASK_TIMEOUT`.

    ``runner`` runs one command line (the CLI's :func:`famcli.cli.runner.run_command`); on a Dask
    cluster it is sent to the workers, so it must be a module-level function. ``command_words``: how
    many leading words of ``command`` name the famcli (sub)command (``analyze rotation`` → 2; the CLI
    knows, from its command tree); default: the leading words that are neither options nor existing paths.
    """
    command = list(command)
    if not command:
        raise InputError("sweep needs a command after --, e.g. -- analyze rotation arena")
    if "-o" in command or "--output" in command or "--out" in command:
        raise InputError("give the sweep's -o before --; each run's output folder is chosen by the sweep")
    if command_words is None:
        command_words = _leading_command_words(command)
    grid = parse_grid(grid_specs)
    if scheduler:
        dask_timeout = parse_dask_timeout(dask_timeout or os.environ.get("FAMCLI_DASK_TIMEOUT") or DASK_TIMEOUT)
    points = grid_points(command, grid)
    # Any argument or grid value naming an existing file or folder is an input the sweep must not replace.
    words = [*command[command_words:], *(v for _, values in grid for v in values)]
    check_output(out, overwrite, inputs=[w for w in words if not w.startswith("-") and Path(w).exists()])
    t0 = time.perf_counter()
    with atomic_dir(out, overwrite=overwrite) as tmp:
        runs_dir = (tmp / "runs").absolute()
        runs_dir.mkdir()
        run = ((lambda pts: _run_dask(runner, pts, runs_dir, scheduler, dask_timeout)) if scheduler
               else (lambda pts: _run_local(runner, pts, runs_dir, jobs)))
        # The first point runs alone: a command that writes no table (build-memory, datasets render …)
        # is told after one run, not after the whole grid. Which commands write a table.csv is not
        # declared anywhere, so this checks what the command does rather than guessing from its name.
        results = run(points[:1])
        if "no_table" in results[0]:
            name = " ".join(command[:command_words]) or command[0]
            raise InputError(f"sweep: famcli {name} writes no table.csv (point 0 wrote {results[0]['no_table']}); "
                             "sweep a command that writes a folder with a table.csv, e.g. analyze rotation")
        results += run(points[1:]) if points[1:] else []
        failed = [(p, r.get("error", "the command wrote no table.csv")) for p, r in zip(points, results) if "rows" not in r]
        if failed:
            p, err = failed[0]
            raise InputError(f"sweep point {p.number} ({p.label}) failed: {err}"
                             + (f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""))
        names = [n for n, _ in grid]
        header: list[str] = ["point", *names]
        rows = []
        for p, r in zip(points, results):
            for row in r["rows"]:
                for key in row:
                    if key not in header:
                        header.append(key)
                rows.append({"point": p.number, **dict(p.params), **row})
        with open(tmp / "table.csv", "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=header, restval="")
            writer.writeheader()
            writer.writerows(rows)
        (tmp / "table.md").write_text(markdown_table(header, [[row.get(h, "") for h in header] for row in rows]))
        (tmp / "summary.json").write_text(json.dumps(
            {"points": [{"point": p.number, "params": dict(p.params), "command": ["famcli", *p.argv],
                         "seconds": r.get("seconds")} for p, r in zip(points, results)]}, indent=2) + "\n")
        write_run_json(tmp, parameters={"command": command, "grid": dict(grid), "jobs": jobs, "scheduler": scheduler},
                       timings_s={"total": time.perf_counter() - t0})
        # Run folders hold absolute temporary paths nowhere; they move with the sweep folder.
    return Path(out)
