"""``famcli datasets info`` and ``famcli datasets merge``."""

from __future__ import annotations

import click

from famcli.cli.options import InputPath, json_option, output_option, overwrite_option

__all__ = ["info", "merge", "format_summary"]


def _num(v, digits: int = 3) -> str:
    """``digits`` decimals without trailing zeros; beyond a billion or below a thousandth, 4 significant digits
    (a coordinate of 1e308 is a damaged pose, not 309 digits to read)."""
    if v is None:
        return "-"
    if isinstance(v, (int, float)) and not isinstance(v, bool) and v != 0 and not 1e-3 <= abs(v) < 1e9:
        return f"{float(v):.4g}"
    return f"{v:.{digits}f}".rstrip("0").rstrip(".") if isinstance(v, float) else str(v)


def format_summary(s: dict) -> str:
    """The text ``famcli datasets info`` prints for a :meth:`Dataset.summary` dict."""
    lines = [f"dataset    {s['name']}  ({s['path']})", f"frames     {s['frames']}"]
    cam = s.get("camera") or {}
    if cam:
        hfov = cam.get("hfov_deg")
        lines.append(f"camera     {cam.get('width')}x{cam.get('height')}"
                     + (f", hfov {_num(float(hfov), 2)}°" if hfov not in (None, "") else ", hfov unknown"))
    seqs = s.get("sequences") or {}
    lines.append(f"sequences  {len(seqs)}")
    w = max([8] + [len(k) for k in seqs])
    for name, n in seqs.items():
        lines.append(f"  {name:<{w}}  {n} frames")
    places = s.get("places") or {}
    lines.append(f"places     {len(places)}")
    if places:
        w = max([5] + [len(k) for k in places])
        lines.append(f"  {'place':<{w}}  {'frames':>6}  {'x [m]':>8}  {'y [m]':>8}  {'headings':>8}  {'largest gap':>11}")
        for name, p in places.items():
            gap = p.get("largest_heading_gap_deg")
            lines.append(f"  {name:<{w}}  {p['frames']:>6}  {_num(p.get('x')):>8}  {_num(p.get('y')):>8}  "
                         f"{p['headings']:>8}  {(_num(gap, 2) + '°') if gap is not None else '-':>11}")
    ranges = s.get("ranges") or {}
    if ranges:
        lines.append("ranges")
        for col, (lo, hi) in ranges.items():
            lines.append(f"  {col:<11}  {_num(lo)} … {_num(hi)}")
    return "\n".join(lines)


@click.command("info")
@click.argument("dataset", type=InputPath())
@json_option
def info(dataset, as_json):
    """Counts, places, sequences, heading coverage per place and pose ranges of DATASET.

    \b
    famcli datasets info arena
    famcli datasets info arena --json
    """
    from famcli.cli.output import check_stdout, echo_json, echo_text
    from famcli.dataset import Dataset

    check_stdout()
    summary = Dataset.read(dataset).summary()  # a missing frame file is reported
    if as_json:
        echo_json(summary)
    else:
        echo_text(format_summary(summary))


@click.command("merge")
@click.argument("datasets", nargs=-1, required=True, type=InputPath())
@output_option("Dataset folder to write.")
@click.option("--name", default=None, help="Name of the merged dataset [default: the output folder's name].")
@overwrite_option
def merge(datasets, output, name, overwrite):
    """Merge DATASETS into one (images copied; clashing sequence names get their dataset's name as prefix).

    \b
    famcli datasets merge turns_a turns_b -o arena
    """
    from famcli.infra.atomic import check_output
    from famcli.dataset import Dataset, merge_datasets
    from famcli.infra.progress import info as note

    check_output(output, overwrite, inputs=datasets)
    merge_datasets(datasets, output, overwrite=overwrite, name=name)
    note(f"merged {len(datasets)} datasets into {output}: {len(Dataset.read(output, check_images=False))} frames")
