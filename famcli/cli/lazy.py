"""Command groups whose subcommands live in their own modules, imported on use."""

from __future__ import annotations

import importlib
import importlib.util
import math

import click

__all__ = ["LazyGroup", "require_finite_floats"]


class _FiniteFloat(click.ParamType):
    """Wraps a float type (FLOAT, FloatRange): NaN and ±inf are no numbers a user means."""

    def __init__(self, inner: click.ParamType):
        self.inner = inner
        self.name = inner.name

    def convert(self, value, param, ctx):
        out = self.inner.convert(value, param, ctx)
        if isinstance(out, float) and not math.isfinite(out):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return out

    def get_metavar(self, *args, **kwargs):
        return self.inner.get_metavar(*args, **kwargs)

    def __getattr__(self, name):  # help rendering asks the inner type (ranges, …)
        return getattr(self.inner, name)


def require_finite_floats(command: click.Command) -> click.Command:
    """Make every float option of ``command`` (and its subcommands) refuse NaN and infinity."""
    if getattr(command, "_famcli_finite", False):
        return command
    for param in command.params:
        if isinstance(param.type, (click.types.FloatParamType,)) and not isinstance(param.type, _FiniteFloat):
            param.type = _FiniteFloat(param.type)
    command._famcli_finite = True
    if isinstance(command, click.Group):
        for sub in command.commands.values():
            require_finite_floats(sub)
    return command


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
                return require_finite_floats(getattr(importlib.import_module(mod), attr))
            except ModuleNotFoundError as exc:
                if exc.name != mod:
                    raise
        cmd = super().get_command(ctx, name)
        return require_finite_floats(cmd) if cmd is not None else None
