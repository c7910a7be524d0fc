"""Beyond the thesis: the mushroom body beside perfect memory and Infomax (REPORT.md's own section).

The thesis compares two memories. famcli adds a third, the mushroom body of Ardin et al. 2016
(famcli/memory/mushroom_body.py), and runs all of them on the thesis's Cyberzoo setup: the rotation
analysis at every place of the arena and the translation analysis of the translation grid, on one
input (raw pixels at the mushroom body's 36 × 10, so the memories, not the inputs, differ). The thesis's
own tables are left as they are. Rotation metrics carry 95 % percentile-bootstrap intervals over the
places (famcli.report.comparison.bootstrap_ci); the translation analysis has one map, so its local
optima are a count.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

import pandas as pd

__all__ = ["MEMORY_SETUPS", "RAW_SIZE", "run_memories", "memories_section"]

#: label → (the memory, its extra options): the thesis's two memories and the mushroom body's two codings.
MEMORY_SETUPS = {
    "perfect memory": ("perfect", ()),
    "Infomax (M = 200, 500 epochs)": ("infomax", ()),
    "mushroom body, threshold (the paper's)": ("mb", ("--mb-coding", "threshold")),
    "mushroom body, top-k": ("mb", ("--mb-coding", "top-k")),
}
#: One input for every memory: the mushroom body's 360 projection neurons (Ardin et al. 2016).
RAW_SIZE = "36x10"


def _key(label: str) -> str:
    memory, extra = MEMORY_SETUPS[label]
    return "-".join([memory, *extra[1::2]])


def run_memories(famcli: Callable[..., None], out: Path, arena: Path, translation: Path) -> Path:
    """Run the rotation and translation analyses with every memory of :data:`MEMORY_SETUPS`; their folder."""
    folder = out / "memories"
    folder.mkdir(exist_ok=True)
    for label, (memory, extra) in MEMORY_SETUPS.items():
        common = ("--representations", "raw", "--raw-size", RAW_SIZE, "--memory", memory, *extra)
        famcli("analyze", "rotation", arena, "-o", folder / f"rotation-{_key(label)}", *common, "--jobs", 2)
        famcli("analyze", "translation", translation, "-o", folder / f"translation-{_key(label)}", *common)
    return folder


def _interval(values, digits: int) -> str:
    from famcli.report.comparison import bootstrap_ci

    value, low, high = bootstrap_ci(values)
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def memories_rows(folder: Path) -> list[dict]:
    """One row per memory: the rotation metrics' means over places (with their intervals) and the
    translation map's local optima."""
    rows = []
    for label in MEMORY_SETUPS:
        places = pd.read_csv(folder / f"rotation-{_key(label)}" / "places.csv", keep_default_na=False)
        summary = json.loads((folder / f"translation-{_key(label)}" / "summary.json").read_text())
        rows.append({"label": label, "places": len(places), "boa": places["boa_pct"].astype(float),
                     "peak_ratio": places["peak_ratio"].astype(float),
                     "correlation": places["correlation"].astype(float),
                     "local_optima": summary["local_optima"]["raw"],
                     "maximum_at_reference": summary["global_maximum_place"]["raw"] == summary["reference"]})
    return rows


def memories_section(folder: Path) -> list[str]:
    """REPORT.md's section: the table, and what the mushroom body changes, in words made from its numbers."""
    from famcli.report.tables import markdown_table

    rows = memories_rows(folder)
    table = markdown_table(
        ["memory", "places", "BoA average [%]", "peak ratio average", "correlation average",
         "translation: local optima", "translation: maximum at the trained place"],
        [(r["label"], r["places"], _interval(r["boa"], 1), _interval(r["peak_ratio"], 3),
          _interval(r["correlation"], 3), r["local_optima"], "yes" if r["maximum_at_reference"] else "no")
         for r in rows])
    from famcli.report.comparison import bootstrap_ci

    by = {r["label"]: r for r in rows}
    perfect, p_low, p_high = bootstrap_ci(by["perfect memory"]["boa"])
    words = []
    for label in ("mushroom body, threshold (the paper's)", "mushroom body, top-k"):
        boa, low, high = bootstrap_ci(by[label]["boa"])
        relation = "larger than" if boa > perfect else "smaller than" if boa < perfect else "equal to"
        apart = "the intervals do not overlap" if high < p_low or low > p_high else \
            "the intervals overlap, so these places do not tell them apart"
        words.append(f"{label}: BoA average {boa:.1f} %, {relation} the perfect memory's {perfect:.1f} % ({apart})")
    return [
        "## Beyond the thesis: the mushroom body beside perfect memory and Infomax", "",
        "The thesis compares two memories; famcli adds the mushroom body of Ardin et al. 2016 (`--memory mb`: "
        "20,000 Kenyon cells of 10 random inputs, 1 % active, the output weights of a trained view's cells set to "
        "0; docs/memories.md). Here all of them run on the Cyberzoo setup above — the rotation analysis at every "
        f"place and the translation grid — on one input, raw pixels at {RAW_SIZE.replace('x', '×')} (the mushroom "
        "body's 360 inputs), so that only the memories differ. Intervals are 95 % percentile bootstraps over the "
        "places; the translation analysis has one map per memory. Homing with the mushroom body is not flown in "
        "this report yet.", "",
        table, "",
        "What it changes: " + "; ".join(words) + ". Under the threshold coding (the paper's), a view that reaches "
        "the one threshold less often than the trained view activates fewer Kenyon cells and scores as quiet: "
        "docs/memories.md says why famcli keeps it and offers top-k.", "",
    ]
