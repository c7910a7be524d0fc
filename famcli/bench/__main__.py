"""``python -m famcli.bench [--quick] [--only NAME] [--out FILE] [--data DIR] [--scale S]``: run every benchmark, print one report."""

from __future__ import annotations

import importlib
import pkgutil
import platform
from pathlib import Path

import click

import famcli.bench as bench_pkg
from famcli.infra.progress import info


def _blas() -> str:
    try:
        import numpy  # noqa: F401  (loads BLAS so threadpoolctl can see it)
        from threadpoolctl import threadpool_info
    except ImportError:  # threadpoolctl is optional here
        return "unknown"
    return ", ".join(f"{i.get('internal_api')} {i.get('version')} ({i.get('num_threads')} threads)"
                     for i in threadpool_info() if i.get("user_api") == "blas") or "not detected"


def _benchmarks() -> list[str]:
    return sorted(m.name for m in pkgutil.iter_modules(bench_pkg.__path__) if m.name.startswith("bench_"))


def _check_only(ctx: click.Context, param: click.Parameter, only: tuple[str, ...]) -> tuple[str, ...]:
    """Refuse a name that is no benchmark (click names the option in its error)."""
    known = {n.removeprefix("bench_") for n in _benchmarks()}
    unknown = [o for o in only if o.removeprefix("bench_") not in known]
    if unknown:
        raise click.BadParameter(f"no benchmark {', '.join(map(repr, unknown))}; the benchmarks are "
                                 f"{', '.join(sorted(known))}")
    return only


@click.command("bench", context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--quick", is_flag=True, help="Fewer repeats and smaller cases.")
@click.option("--only", multiple=True, metavar="NAME", callback=_check_only, help="Run only bench_NAME (repeatable).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the report to this Markdown file.")
@click.option("--data", "data_dir", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              envvar="FAMCLI_SHARED_DATASETS",
              help="Folder holding real datasets, e.g. famcli's cache after make fetch-data (default: "
                   "$FAMCLI_SHARED_DATASETS); benchmarks that need real imagery say so without it.")
@click.option("--scale", type=click.Choice(["small", "default", "large"]), default="default", show_default=True,
              help="Sizes of the scaling benchmark (bench_scaling): small is a quarter, large four times the "
                   "largest default sizes.")
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
def bench(quick: bool, only: tuple[str, ...], out: Path | None, data_dir: Path | None, scale: str, debug: bool) -> None:
    """Run famcli's benchmarks and print one Markdown report."""
    bench_pkg.SCALE = scale
    names = _benchmarks()
    if only:
        names = [n for n in names if n.removeprefix("bench_") in only or n in only]
    parts = [
        "# famcli benchmarks",
        "",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, BLAS: {_blas()}. "
        "Times are medians of repeated runs measured side by side in one run.",
        "",
    ]
    for name in names:
        info(f"running {name} …")
        text = importlib.import_module(f"famcli.bench.{name}").run(quick=quick, data_dir=data_dir).markdown()
        click.echo(text)
        parts.append(text)
    if out:
        from famcli.infra.atomic import atomic_file

        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_file(out, overwrite=True) as tmp:
            tmp.write_text("\n".join(parts))
        info(f"wrote {out}")


def main(argv: list[str] | None = None) -> None:
    from famcli.cli.main import main as famcli_main

    famcli_main(argv, command=bench, prog_name="python -m famcli.bench")


if __name__ == "__main__":
    from famcli.cli.main import run_as_program

    run_as_program(main)
