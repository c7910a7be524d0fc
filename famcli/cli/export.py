"""``famcli export c``: a trained familiarity model as dependency-free C99 for an autopilot."""

from __future__ import annotations

from pathlib import Path

import click

from famcli.cli.options import InputPath, output_option, overwrite_option, textons_option

__all__ = ["export"]


def _c_prefix(ctx: click.Context, param: click.Parameter, value: str) -> str:
    """--name must make C identifiers that C does not reserve: a command-line mistake (exit 2), not a data error."""
    from famcli.export import check_prefix
    from famcli.infra.errors import ParameterError

    try:
        return check_prefix(value)
    except ParameterError as exc:
        raise click.BadParameter(str(exc).removeprefix(f"name {value!r} ").replace("is not", f"{value!r} is not", 1),
                                 ctx, param) from None


@click.group()
def export() -> None:
    """Export a trained model for an autopilot (docs/export-c.md)."""


@export.command("c")
@click.argument("memory", type=InputPath())
@output_option("Folder to write NAME_model.h, NAME_model.c and NAME_main.c into (built atomically).")
@textons_option("the one the memory was built with (a texton memory needs it)")
@click.option("--name", "name", default="famcli", show_default=True, metavar="PREFIX", callback=_c_prefix,
              help="Prefix of the files and of every public C identifier: an ASCII letter, then letters, digits "
                   "and _.")
@click.option("--uint8", "uint8", is_flag=True,
              help="Store the memory's views (perfect) or weights (Infomax) as uint8 codes with one offset and scale "
                   "(a quarter of the bytes; the header states the scale) instead of float32.")
@overwrite_option
def c(memory: Path, output: Path, textons, name: str, uint8: bool, overwrite: bool) -> None:
    """Write MEMORY (from famcli build-memory) as C99 needing only the C standard library.

    \b
    The C encodes a frame as the memory's representation does, scores it as the memory does,
    and takes one step of the window strategy (famcli simulate homing --strategy window):
    the same windows, familiarities and heading as Python, under any C standard and
    optimisation (gnu99, -O3, -march=native, aarch64, Cortex-A9: docs/export-c.md).
      famcli export c route-raw.npz -o route-c --name route
      cc -std=c99 -O2 route-c/route_main.c route-c/route_model.c -lm -o route-homing
    """
    import famcli
    from famcli.infra.atomic import check_output
    from famcli.infra.errors import InputError
    from famcli.export import write_c_model
    from famcli.features import crop as crops
    from famcli.model import load_model
    from famcli.infra.progress import info
    from famcli.infra.provenance import sha256_file
    from famcli.cli.output import check_stdout, echo_text

    check_output(output, overwrite, inputs=[memory, textons])
    check_stdout()  # the output's path is printed there
    if not memory.is_file():
        raise InputError(f"memory not found: {memory}")
    model = load_model(memory, textons=textons)
    provenance = {
        "famcli": famcli.__version__,
        "memory file": f"{memory.name} (sha256 {sha256_file(memory)})",
        **({"texton dictionary": f"{Path(textons).name} (sha256 {sha256_file(textons)})"} if textons else {}),
        "representation": model.representation.describe(),
        "memory": model.memory.kind,
        "crop": crops.describe(model.crop),
    }
    files = write_c_model(model, output, name=name, provenance=provenance, uint8=uint8, overwrite=overwrite)
    info(f"wrote {', '.join(p.name for p in files)} into {output} ({model.describe()})")
    echo_text(str(output), written=output)
