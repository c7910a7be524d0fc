"""Result tables in the thesis's layout (Table III): one row per metric, one column per representation.

Tables are written as CSV (numbers at full precision) and Markdown (rounded like the thesis).
"""

from __future__ import annotations

import csv
import math
import numbers
import os
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

__all__ = ["ROTATION_ROWS", "rotation_table_rows", "smoothing_table", "translation_table_rows", "write_table_csv", "write_table_md",
           "format_value", "markdown_table"]

#: (label, key in the per-representation aggregate dict) in the order of Table III.
ROTATION_ROWS: tuple[tuple[str, str], ...] = (
    ("BoA average [%]", "boa_mean_pct"),
    ("BoA std. dev. [%]", "boa_std_pct"),
    ("Peak ratio average", "peak_ratio_mean"),
    ("Peak ratio std. dev.", "peak_ratio_std"),
    ("Correlation coefficient average", "correlation_mean"),
    ("Correlation coefficient std. dev.", "correlation_std"),
)


def rotation_table_rows(table: Mapping[str, Mapping[str, float]], representations: Sequence[str]) -> list[list]:
    """Rows ``[label, value per representation…]`` of the rotation table, plus the place count."""
    rows = [[label] + [table[r][key] for r in representations] for label, key in ROTATION_ROWS]
    rows.append(["Places"] + [table[r]["n_places"] for r in representations])
    return rows


def smoothing_table(metrics: Mapping[str, Any], representations: Sequence[str],
                    step_deg: float) -> tuple[list[str], list[list]]:
    """Header and rows of the smoothing sweep: per representation and span, BoA and |peak offset| (mean, s.d.).

    The span column names its unit (degrees, or samples of ``step_deg``), as the reading counts it.
    """
    unit = "deg" if metrics["span_unit"] == "deg" else f"samples of {step_deg:g}°"
    header = ["representation", f"span [{unit}] ({metrics['smoothing_method']})", "BoA average [%]",
              "BoA std. dev. [%]", "Peak offset average [deg]", "Peak offset std. dev. [deg]"]
    rows = []
    for r in representations:
        for span in metrics["spans"]:
            key = f"{span:g}"
            rows.append([r, key, metrics["smoothing"][r][key], metrics["smoothing_std"][r][key],
                         metrics["peak_offset"][r][key], metrics["peak_offset_std"][r][key]])
    return header, rows


def translation_table_rows(n_optima: Mapping[str, int], representations: Sequence[str]) -> list[list]:
    """The translation table: the number of local optima (Table II / last row of Table III)."""
    return [["Number of local optima"] + [int(n_optima[r]) for r in representations]]


def format_value(v) -> str:
    """Three significant digits, as the thesis prints them (NaN as 'n/a')."""
    if isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_)):
        return str(int(v))
    v = float(v)
    if not math.isfinite(v):
        return "n/a"
    if v == 0:
        return "0"
    return f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def markdown_table(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    """A GitHub Markdown table: numbers formatted with :func:`format_value`, text as it is.

    A column whose cells are all numbers is right-aligned; any other column is left as Markdown
    sets it. This is the one Markdown table writer (analyses, homing, sweeps, the reproduction
    report and the benchmarks use it).
    """
    rows = [list(r) for r in rows]

    def cell(v):
        return format_value(v) if _is_number(v) else str(v)

    numeric = [bool(rows) and all(_is_number(r[k]) for r in rows) for k in range(len(header))]
    lines = ["| " + " | ".join(map(str, header)) + " |", "|" + "|".join("---:" if n else "---" for n in numeric) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table_csv(path: os.PathLike | str, header: Sequence[str], rows: Sequence[Sequence]) -> Path:
    path = Path(path)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow(["" if (isinstance(v, float) and not math.isfinite(v)) else v for v in row])
    return path


def write_table_md(path: os.PathLike | str, title: str, header: Sequence[str], rows: Sequence[Sequence],
                   notes: Sequence[str] = ()) -> Path:
    path = Path(path)
    text = f"# {title}\n\n" + markdown_table(header, rows)
    if notes:
        text += "\n" + "\n".join(f"- {n}" for n in notes) + "\n"
    path.write_text(text)
    return path
