"""``famcli sweep``: one famcli command over a grid of options, one table."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import click

from famcli.cli.options import dask_options, jobs_option, output_option, overwrite_option

__all__ = ["sweep"]


def _command_name_length(command: Sequence[str]) -> int:
    """How many leading words of ``command`` name the famcli (sub)command (``analyze rotation`` → 2)."""
    root = click.get_current_context().find_root()
    group, n = root.command, 0
    ctx = root
    while isinstance(group, click.Group) and n < len(command):
        group = group.get_command(ctx, command[n])
        if group is None:
            break
        n += 1
    return n


@click.command(context_settings={"ignore_unknown_options": True})
@output_option("Output folder of the sweep.")
@click.option("--param", "params", multiple=True, metavar="NAME=V1,V2,…",
              help="An option of the command and its values (repeatable; the grid is their product). "
                   "Use ';' between values that contain commas.")
@jobs_option
@dask_options
@overwrite_option
@click.argument("command", nargs=-1, type=click.UNPROCESSED, required=True)
def sweep(output: Path, params: tuple[str, ...], jobs: int, scheduler: str | None, dask_timeout: str, overwrite: bool,
          command: tuple[str, ...]) -> None:
    """Run a famcli COMMAND at every point of a parameter grid and collect one table.

    \b
    Example: BoA for three raw sizes and two smoothing spans:
      famcli sweep -o sweep-raw --param raw-size=16x12,32x18,64x36 --param step=5,10 \\
          -- analyze rotation arena --representations raw
    Writes OUT/table.csv and table.md (each run's table.csv with the grid values in front),
    OUT/runs/NNN/ (every run's own outputs), summary.json and run.json.
    """
    from famcli.cli.output import check_stdout, echo_text
    from famcli.cli.runner import run_command
    from famcli.sweep import run_sweep

    check_stdout()  # the report goes there: a closed one is refused before the runs
    run_sweep(command, params, output, run_command, jobs=jobs, scheduler=scheduler, overwrite=overwrite,
              dask_timeout=dask_timeout, command_words=_command_name_length(command))
    echo_text(f"wrote {output}/table.csv ({len(list(Path(output, 'runs').iterdir()))} runs)", written=output)
