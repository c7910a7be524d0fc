"""``famcli extract``: recordings → dataset (one module per source)."""

from __future__ import annotations

import click

from famcli.cli.lazy import LazyGroup

__all__ = ["extract"]


@click.group(
    cls=LazyGroup,
    subcommands={
        "video": ("famcli.cli.extract_video", "video"),
        "images": ("famcli.cli.extract_images", "images"),
        "bag": ("famcli.cli.extract_bag", "bag"),
        "panorama": ("famcli.cli.extract_panorama", "panorama"),
        "bob": ("famcli.cli.datasets_bob", "extract_bob"),
    },
)
def extract() -> None:
    """Turn videos, ROS bags, panoramas or image folders into a famcli dataset."""
