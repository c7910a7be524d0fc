"""Command groups whose subcommands live in their own modules, imported on use."""

from __future__ import annotations

import functools
import importlib
import importlib.util
import math
import re

import click

from famcli.infra.errors import FamcliError

__all__ = ["LazyGroup", "require_finite_floats", "map_parameter_errors"]


_FINITE_CLASSES: dict[type, type] = {}


def _finite_class(cls: type) -> type:
    """A subclass of a float type (FLOAT, FloatRange) whose values must be finite.

    Subclassing (not wrapping) keeps click's help for ranges (``x>0``) intact.
    """
    if cls not in _FINITE_CLASSES:
        def convert(self, value, param, ctx):
            out = cls.convert(self, value, param, ctx)
            if isinstance(out, float) and not math.isfinite(out):
                self.fail(f"{value!r} is not a finite number", param, ctx)
            return out

        _FINITE_CLASSES[cls] = type(f"Finite{cls.__name__}", (cls,), {"convert": convert, "_famcli_finite": True})
    return _FINITE_CLASSES[cls]


def require_finite_floats(command: click.Command) -> click.Command:
    """Make every float option of ``command`` (and its subcommands) refuse NaN and infinity."""
    if getattr(command, "_famcli_finite", False):
        return command
    for param in command.params:
        if isinstance(param.type, click.types.FloatParamType) and not getattr(param.type, "_famcli_finite", False):
            param.type.__class__ = _finite_class(type(param.type))
    command._famcli_finite = True
    if isinstance(command, click.Group):
        for sub in command.commands.values():
            require_finite_floats(sub)
    return command


def option_message(message: str, param: str, command: click.Command) -> str:
    """``message`` with the library's parameter names replaced by ``command``'s options.

    The library writes a parameter as ```name``` (backquotes; always replaced,
    by the option or by the bare name when the command has none), or plainly
    when the name has an underscore (``start_s``: replaced wherever it stands as
    a word). A plain ``param`` without an underscore (``every``) is replaced at
    its first occurrence only, so that ordinary words stay as written. An option
    stands for the parameter of its own name and for those it declares as
    ``library_names`` (``--infomax-units`` for ``n_novelty``,
    :class:`famcli.cli.options.Option`). A name inside a path or a file name
    (``out/size.png``) is not a parameter.
    """
    options = [opt for opt in command.params if isinstance(opt, click.Option) and opt.name and not opt.hidden]
    flags = {opt.name: max(opt.opts, key=len) for opt in options}
    for opt in options:
        for name in getattr(opt, "library_names", ()):
            flags.setdefault(name, max(opt.opts, key=len))

    def word(name: str) -> str:
        return rf"(?<![\w./\\-]){re.escape(name)}(?![\w/\\-]|\.\w)"

    quoted = re.findall(r"`(\w+)`", message)
    message = re.sub(r"`(\w+)`", lambda m: flags.get(m.group(1), m.group(1)), message)
    for name, flag in flags.items():
        if "_" in name:
            message = re.sub(word(name), flag, message)
    if param in flags and "_" not in param and param not in quoted:
        message = re.sub(word(param), flags[param], message, count=1)
    return message


def map_parameter_errors(command: click.Command) -> click.Command:
    """Report a library :class:`ParameterError` raised by ``command`` in the words of its options.

    The library names its own parameters (``start_s``); the user typed
    ``--start``. Applied to subcommands of groups as well.
    """
    if getattr(command, "_famcli_mapped", False):
        return command
    command._famcli_mapped = True
    if isinstance(command, click.Group):
        for sub in command.commands.values():
            map_parameter_errors(sub)
    if command.callback is None:
        return command
    callback = command.callback

    @functools.wraps(callback)
    def run(*args, **kwargs):
        try:
            return callback(*args, **kwargs)
        except FamcliError as exc:
            # ParameterError, and any famcli error that names the parameter it is about
            param = getattr(exc, "param", None)
            if param is not None:
                exc.args = (option_message(str(exc), param, command),)
            raise

    command.callback = run
    return command


def _with_run_options(command: click.Command) -> click.Command:
    """``-q``/``-v`` after the subcommand as before it, on every leaf command (famcli.cli.options)."""
    if getattr(command, "_famcli_run_options", False):
        return command
    command._famcli_run_options = True
    if isinstance(command, click.Group):
        for sub in command.commands.values():
            _with_run_options(sub)
    else:
        from famcli.cli.options import add_run_options

        add_run_options(command)
    return command


def _prepared(command: click.Command) -> click.Command:
    return _with_run_options(map_parameter_errors(require_finite_floats(command)))


class LazyGroup(click.Group):
    """A click group with ``subcommands = {name: (module, attribute)}`` loaded lazily."""

    def __init__(self, *args, subcommands: dict[str, tuple[str, str]] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.subcommands = dict(subcommands or {})

    def list_commands(self, ctx):
        names = [n for n, (mod, _) in self.subcommands.items() if importlib.util.find_spec(mod) is not None]
        return sorted(set(names) | set(super().list_commands(ctx)))

    def get_command(self, ctx, name):
        if name in self.subcommands:
            mod, attr = self.subcommands[name]
            try:
                return _prepared(getattr(importlib.import_module(mod), attr))
            except ModuleNotFoundError as exc:
                if exc.name != mod:
                    raise
        cmd = super().get_command(ctx, name)
        return _prepared(cmd) if cmd is not None else None
