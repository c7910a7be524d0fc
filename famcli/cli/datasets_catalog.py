"""``famcli datasets list`` and ``famcli datasets fetch``: the dataset catalog."""

from __future__ import annotations

from pathlib import Path

import click

from famcli.cli.options import InputPath, complete_catalog, json_option

__all__ = ["list_datasets", "fetch"]

_cache_option = click.option(
    "--cache", "cache_dir", type=InputPath(file_okay=False), default=None, envvar="FAMCLI_CACHE", show_envvar=True,
    help="Cache folder (default: $FAMCLI_CACHE, else the OS cache folder for famcli).")


def _size(n_bytes: int) -> str:
    if not n_bytes:
        return "-"
    if n_bytes >= 1 << 20:
        return f"{n_bytes / (1 << 20):.1f} MB"
    return f"{n_bytes / 1024:.0f} kB"


@click.command("list")
@_cache_option
@json_option
def list_datasets(cache_dir: Path | None, as_json: bool) -> None:
    """List the datasets famcli knows: name, kind, licence, size, indoor, cached."""
    from famcli import catalog
    from famcli.cli.output import echo_json, echo_text

    cache = cache_dir if cache_dir is not None else catalog.default_cache_dir()
    rows, records = [], []
    for e in catalog.entries():
        path = None
        if e["kind"] == "world":
            cached = "built-in"
        else:
            path = catalog.cached_path(e, cache)
            cached = "yes" if path is not None else "no"
        rows.append((e["name"], e["kind"], e["licence"], _size(e.get("size_bytes", 0)),
                     "yes" if e.get("indoor") else "no", cached))
        records.append({"name": e["name"], "kind": e["kind"], "licence": e["licence"],
                        "size_bytes": int(e.get("size_bytes", 0) or 0), "indoor": bool(e.get("indoor")),
                        "cached": cached != "no", "path": None if path is None else str(path)})
    if as_json:
        echo_json(records)
        return
    head = ("name", "kind", "licence", "size", "indoor", "cached")
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    echo_text("\n".join([fmt.format(*head).rstrip(), *(fmt.format(*r).rstrip() for r in rows), "", f"cache: {cache}"]))


@click.command("fetch")
@click.argument("names", nargs=-1, metavar="NAME...", shell_complete=complete_catalog)
@_cache_option
@click.option("--from", "from_dir", type=InputPath(), default=None,
              help="Import from a local copy: look for each file in DIR and DIR/<collection>/ (checksums verified).")
@click.option("--base-url", default=None, envvar="FAMCLI_CATALOG_BASE_URL", show_envvar=True,
              help="Download BASE_URL/<file> instead of the catalog URL (a mirror; $FAMCLI_CATALOG_BASE_URL).")
@click.option("--force", is_flag=True, help="Fetch again even if a verified copy is cached.")
@click.option("--all", "fetch_all", is_flag=True, help="Fetch every dataset of the catalog (about 24 MB).")
def fetch(names: tuple[str, ...], cache_dir: Path | None, from_dir: Path | None, base_url: str | None,
          force: bool, fetch_all: bool) -> None:
    """Download catalog datasets into the cache (SHA-256 verified) and print their paths.

    NAME is a dataset (see famcli datasets list) or a collection, e.g. polyhaven-hdri for all
    12 Poly Haven panoramas.
    """
    from famcli import catalog
    from famcli.cli.output import check_stdout, echo_text
    from famcli.infra.progress import info, is_quiet

    if not names and not fetch_all:
        raise click.UsageError("name at least one dataset, or use --all", ctx=click.get_current_context())
    check_stdout()  # the paths are the result (famcli datasets fetch NAME in $(…)): never fetched for nobody
    # unknown names fail before anything is fetched
    for name in catalog.expand_names(names, fetch_all=fetch_all):
        path = catalog.fetch(name, cache_dir=cache_dir, from_dir=from_dir, base_url=base_url, force=force,
                             show_progress=not is_quiet())
        info(f"{name}: {path}")
        echo_text(str(path), written=path)
