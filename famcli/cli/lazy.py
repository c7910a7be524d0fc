"""Command groups whose subcommands live in their own modules, imported on use."""

from __future__ import annotations

import importlib
import importlib.util
import math

import click

__all__ = ["LazyGroup", "require_finite_floats"]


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
