"""Errors a user can cause.

Every exception derived from :class:`FamcliError` is reported by the CLI as a
single ``Error: …`` line on stderr with a non-zero exit status and no traceback
(``famcli --debug`` shows it).
"""

from __future__ import annotations

__all__ = ["FamcliError", "DatasetError", "InputError", "OutputExistsError"]


class FamcliError(Exception):
    """An error caused by the user's input, reported as one line."""

    exit_code = 1


class InputError(FamcliError):
    """An input file or option cannot be used (missing, corrupt, wrong kind)."""


class DatasetError(FamcliError):
    """A dataset folder does not follow the famcli dataset format."""


class OutputExistsError(FamcliError):
    """The output exists and ``--overwrite`` was not given."""
