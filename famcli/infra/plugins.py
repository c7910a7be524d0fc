"""Plugins: representations and memories found through entry points (docs/plugins.md).

A package adds a representation or a memory by naming its class in the entry-point group
``famcli.representations`` or ``famcli.memories`` (``name = "package.module:Class"``), as rasterio's
``rio`` finds its subcommands and pytest its plugins. famcli's own are registered the same way (its
``pyproject.toml``). Each group is read once per process, when a registry is first asked for its names.

A plugin that does not import, or whose class does not have the interface, is one warning naming the
plugin; famcli goes on without it. So is a plugin that reuses a name already taken.
"""

from __future__ import annotations

from typing import Any, Callable

__all__ = ["load_plugins", "check_plugin_class", "REPRESENTATIONS", "MEMORIES"]

#: The entry-point groups.
REPRESENTATIONS = "famcli.representations"
MEMORIES = "famcli.memories"

_loaded: set[str] = set()


def load_plugins(group: str, accept: Callable[[str, Any], str | None]) -> None:
    """Load every entry point of ``group`` once per process.

    ``accept(name, obj)`` registers the loaded object and returns None, or returns why it refuses it
    (the wrong kind of class, a name already taken); a refusal, like an import error, is one
    ``Warning:`` line naming the plugin.
    """
    if group in _loaded:
        return
    _loaded.add(group)
    from importlib.metadata import entry_points

    from famcli.infra.progress import warn

    for ep in sorted(entry_points(group=group), key=lambda e: e.name):
        try:
            obj = ep.load()
        except Exception as exc:  # noqa: BLE001  (any error of a plugin's import is the plugin's, not famcli's)
            first = (str(exc).strip().splitlines() or [""])[0]
            reason = f"it does not import ({type(exc).__name__}{': ' + first if first else ''})"
        else:
            reason = accept(ep.name, obj)
        if reason:
            warn(f"plugin {ep.name!r} ({ep.value}, entry point group {group}) is ignored: {reason}")


def check_plugin_class(name: str, obj: Any, base: type, name_attr: str, registry: dict[str, type]) -> str | None:
    """Why ``obj`` cannot be the plugin ``name`` of ``registry`` (a concrete subclass of ``base`` whose
    ``name_attr`` is ``name``, the name free or already its own), or None after registering it."""
    import inspect

    if not (isinstance(obj, type) and issubclass(obj, base)):
        return f"it is not a subclass of {base.__module__}.{base.__qualname__}"
    if inspect.isabstract(obj):
        return f"{obj.__qualname__} does not implement {', '.join(sorted(obj.__abstractmethods__))}"
    if getattr(obj, name_attr, None) != name:
        return f"{obj.__qualname__}.{name_attr} is {getattr(obj, name_attr, None)!r}, not the entry point's name {name!r}"
    taken = registry.get(name)
    if taken is not None and taken is not obj:
        return f"the name {name!r} is taken by {taken.__module__}.{taken.__qualname__}"
    registry[name] = obj
    return None
