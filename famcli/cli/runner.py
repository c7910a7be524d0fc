"""Run a famcli command line inside this process (for ``famcli sweep`` and ``make reproduce``).

The library never imports the CLI; what runs commands (a sweep's workers, the reproduction) is
handed :func:`run_command`.
"""

from __future__ import annotations

from typing import Sequence

import click

from famcli.infra.errors import FamcliError

__all__ = ["CommandError", "run_command"]


class CommandError(FamcliError):
    """A famcli command stopped on a user error; the message is the one ``famcli`` would print."""


def run_command(argv: Sequence[object]) -> None:
    """Run ``famcli ARGV`` in this process.

    Raises
    ------
    CommandError
        The command stopped on a user error (a bad option, a missing input …), with the message
        ``famcli`` prints after ``Error:`` (library parameter names mapped to the command's options).
    """
    from famcli.cli.main import cli

    args = [str(a) for a in argv]
    try:
        rc = cli.main(args=args, prog_name="famcli", standalone_mode=False)
    except FamcliError as exc:
        raise CommandError(str(exc)) from exc
    except click.exceptions.Exit as exc:  # --help, --version
        if exc.exit_code:
            raise CommandError(f"exit status {exc.exit_code}") from exc
        return
    except click.exceptions.Abort as exc:
        raise CommandError("aborted") from exc
    except click.ClickException as exc:
        raise CommandError(exc.format_message()) from exc
    if isinstance(rc, int) and rc:
        raise CommandError(f"exit status {rc}")
