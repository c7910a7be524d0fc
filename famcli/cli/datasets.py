"""``famcli datasets``: inspect, import/export, fetch and render datasets."""

from __future__ import annotations

import click

from famcli.cli.lazy import LazyGroup

__all__ = ["datasets"]


@click.group(
    cls=LazyGroup,
    subcommands={
        "info": ("famcli.cli.datasets_info", "info"),
        "merge": ("famcli.cli.datasets_info", "merge"),
        "import-bob": ("famcli.cli.datasets_bob", "import_bob"),
        "export-bob": ("famcli.cli.datasets_bob", "export_bob"),
        "list": ("famcli.cli.datasets_catalog", "list_datasets"),
        "fetch": ("famcli.cli.datasets_catalog", "fetch"),
        "render": ("famcli.cli.datasets_render", "render"),
    },
)
def datasets() -> None:
    """Inspect, import, export, fetch and render datasets."""
