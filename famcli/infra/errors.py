"""Errors a user can cause.

Every exception derived from :class:`FamcliError` is reported by the CLI as a
single ``Error: …`` line on stderr with a non-zero exit status and no traceback
(``famcli --debug`` shows it). Anything else reaching the CLI is famcli's own
bug and is reported as an internal error (exit 3).

The library never names a command-line flag. An error about one argument of a
library function is a :class:`ParameterError` that names the library's own
parameter (``learning_rate``); the CLI maps that name to the option the user
typed (``--learning-rate``).
"""

from __future__ import annotations

__all__ = [
    "FamcliError",
    "DatasetError",
    "InputError",
    "ParameterError",
    "NotFittedError",
    "OutputExistsError",
    "OutputError",
]


class FamcliError(Exception):
    """An error caused by the user's input or environment, reported as one line."""

    exit_code = 1


class InputError(FamcliError):
    """An input file or option cannot be used (missing, corrupt, wrong kind)."""


class ParameterError(InputError, ValueError):
    """A library parameter has a value it cannot take.

    Parameters
    ----------
    param : str
        The library's name of the parameter (e.g. ``"learning_rate"``). The
        message should name it in those words; the CLI replaces the name with
        its option (``--learning-rate``) where the command has one.
    message : str
        One line saying what is wrong and, where it helps, what would work.

    Also a :class:`ValueError`, so library users catching that keep working.
    """

    def __init__(self, param: str, message: str):
        super().__init__(message)
        self.param = param


class NotFittedError(FamcliError, AttributeError):
    """An estimator (representation, dictionary, memory) was used before ``fit``.

    Also an :class:`AttributeError`, as scikit-learn's ``NotFittedError`` is.
    """


class DatasetError(FamcliError):
    """A dataset folder does not follow the famcli dataset format."""


class OutputExistsError(FamcliError):
    """The output exists and the ``overwrite`` parameter was not set.

    Its message names the parameter as ```overwrite```; the CLI shows the option.
    """

    param = "overwrite"


class OutputError(FamcliError):
    """The output cannot be written: a full disk, a read-only file system, a missing permission."""
