"""``famcli doctor``: what famcli runs on (famcli.doctor)."""

from __future__ import annotations

import click

from famcli.cli.options import json_option

__all__ = ["doctor"]


@click.command("doctor")
@json_option
def doctor(as_json: bool) -> None:
    """Versions of famcli, Python and its libraries; OpenCV's video support; BLAS; the cache; a C compiler.

    \b
    For a bug report or a new machine: which video codecs OpenCV writes and reads back here (it
    writes 4 frames of each in a temporary folder), which BLAS numpy uses and on how many threads,
    where the dataset cache is and what it holds, whether a C compiler is on the PATH.
    """
    from famcli.cli.output import check_stdout, echo_json, echo_text
    from famcli.doctor import environment_report, format_report

    check_stdout()  # before the codec checks (they write videos)
    report = environment_report()
    if as_json:
        echo_json(report)
    else:
        echo_text(format_report(report))
