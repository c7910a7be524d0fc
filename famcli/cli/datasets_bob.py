"""``famcli datasets import-bob`` / ``export-bob`` (and ``famcli extract bob``): BoB robotics image databases."""

from __future__ import annotations

from pathlib import Path

import click

from famcli.cli.options import InputPath, follow_symlinks_option, output_option, overwrite_option

__all__ = ["import_bob", "export_bob", "extract_bob"]


def _import(database: Path, output: Path, name: str | None, headings_from_positions: bool, follow_symlinks: bool,
            overwrite: bool) -> None:
    from famcli.infra.progress import info
    from famcli.sources.bob import import_bob as _do

    stats = _do(database, output, overwrite=overwrite, name=name, headings_from_positions=headings_from_positions,
                follow_symlinks=follow_symlinks)
    info(f"imported BoB {stats['type']} database {stats['name']}: {stats['frames']} frames → {output}")


def _import_command(command_name: str, help_text: str) -> click.Command:
    @click.command(command_name, help=help_text)
    @click.argument("database", type=InputPath())
    @output_option("Dataset folder to write.")
    @click.option("--name", default=None, help="Dataset (and sequence) name [default: the database folder's name].")
    @click.option("--headings-from-positions", is_flag=True,
                  help="Recompute route headings from positions (as BoB does) instead of the CSV's.")
    @follow_symlinks_option
    @overwrite_option
    def command(database, output, name, headings_from_positions, follow_symlinks, overwrite):
        _import(database, output, name, headings_from_positions, follow_symlinks, overwrite)

    return command


_HELP = """Import a BoB robotics image database (database_entries.csv + database_metadata.yaml + images).

\b
Positions mm → m; BoB's heading (clockwise from +y) → famcli's (counter-clockwise from +x):
heading_deg = 90 − bob_heading. Grid cells become places "x_y_z".
    famcli datasets import-bob example_grid -o grid
"""

import_bob = _import_command("import-bob", _HELP)
extract_bob = _import_command("bob", _HELP)


@click.command("export-bob")
@click.argument("dataset", type=InputPath())
@output_option("BoB database folder to write.")
@overwrite_option
def export_bob(dataset, output, overwrite):
    """Write a famcli DATASET as a BoB robotics image database, as BoB writes it.

    \b
    famcli datasets export-bob grid -o example_grid_again
    """
    from famcli.infra.progress import info
    from famcli.sources.bob import export_bob as _do

    stats = _do(dataset, output, overwrite=overwrite)
    info(f"wrote BoB {stats['type']} database with {stats['frames']} entries → {output}")
