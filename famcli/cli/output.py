"""Tables on stdout: ``--json`` and ``-o -`` (one shape in every command).

A table printed as JSON is a list of records: one object per row, with the CSV's columns in order,
numbers as numbers (whole numbers without a fraction, others to full precision) and missing values as
``null``.
Any other document (``datasets info --json``) is one object, indented by 2.

Everything a command prints on stdout (a table, a report, the path of what it wrote) goes through this
module: a closed standard output is refused before the command's work (:func:`check_stdout`), and a full
one or a closed pipe is one ``Error:`` line and exit 1 (docs/terminal.md), never a silent success.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import click

__all__ = ["table_json", "echo_json", "echo_table_json", "echo_text", "echo_dataset_summary", "write_table_file",
           "check_stdout"]


def _plain(value: Any) -> Any:
    """A cell as JSON has it: numpy scalars as Python numbers, NaN/empty as null, 2.0 as 2."""
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return None
    if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
        return int(value)
    if isinstance(value, str) and value == "":
        return None
    return value


def table_json(table) -> str:
    """A pandas DataFrame as a JSON list of records (see the module docstring)."""
    columns = [str(c) for c in table.columns]
    records = [{c: _plain(v) for c, v in zip(columns, row)} for row in table.itertuples(index=False, name=None)]
    return json.dumps(records, indent=2, ensure_ascii=False)


def check_stdout() -> None:
    """Refuse to print a result to a closed standard output (``famcli … --json >&-``): click would drop it silently.

    Raises :class:`~famcli.infra.errors.OutputError`; every command that prints on stdout calls it before its work.
    """
    from famcli.infra.atomic import STDOUT, check_output

    check_output(STDOUT, overwrite=True, streams=True)


def _echo(text: str, written: Any = None) -> None:
    check_stdout()
    try:
        click.echo(text)
    except OSError as exc:  # a full disk behind the redirection, a reader that closed the pipe
        from famcli.infra.atomic import os_error_cause
        from famcli.infra.errors import OutputError

        cause = os_error_cause(exc) or ("the reader closed it" if isinstance(exc, BrokenPipeError) else exc.strerror)
        done = f" ({written} was written in full; only this report is lost)" if written is not None else ""
        raise OutputError(f"cannot write standard output: {cause}{done}") from None


def echo_text(text: str, written: Any = None) -> None:
    """Print ``text`` (a table, a report, a path) on stdout (OutputError when stdout is closed or full).

    ``written``: the output the command finished before printing, named in the error (it is whole).
    """
    _echo(text, written)


def echo_dataset_summary(output: Path) -> None:
    """The line every extract command prints for the dataset it wrote: ``OUT: N frames, S sequences, P places``."""
    from famcli.dataset import frame_counts

    n_frames, n_seq, n_places = frame_counts(output)
    echo_text(f"{output}: {n_frames} frame{'s' * (n_frames != 1)}, {n_seq} sequence{'s' * (n_seq != 1)}, "
              f"{n_places} place{'s' * (n_places != 1)}", written=output)


def echo_json(document: Any) -> None:
    """Print a JSON document on stdout (OutputError when stdout is closed or full)."""
    _echo(json.dumps(document, indent=2, ensure_ascii=False))


def echo_table_json(table, written: Any = None) -> None:
    """Print a DataFrame as a JSON list of records on stdout (OutputError when stdout is closed or full).

    ``written``: the output folder the table came from, named in the error (it is whole).
    """
    _echo(table_json(table), written)


def write_table_file(table, path: Path, as_json: bool = False) -> None:
    """Write ``table`` to ``path`` as CSV (``%.10g``) or, ``as_json``, a JSON list of records.

    ``path`` is the temporary file of :func:`famcli.infra.atomic.atomic_file` (``streams=True``: ``-o -``
    reaches standard output through it).
    """
    if as_json:
        Path(path).write_text(table_json(table) + "\n", encoding="utf-8")
    else:
        table.to_csv(path, index=False, float_format="%.10g")
