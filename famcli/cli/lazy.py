"""Command groups whose subcommands live in their own modules, imported on use."""

from __future__ import annotations

import importlib
import importlib.util

import click

__all__ = ["LazyGroup"]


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
                return getattr(importlib.import_module(mod), attr)
            except ModuleNotFoundError as exc:
                if exc.name != mod:
                    raise
        return super().get_command(ctx, name)
