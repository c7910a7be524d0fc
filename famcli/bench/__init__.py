"""Benchmarks: tables of ratios measured side by side in one run (medians).

Each ``famcli/bench/bench_*.py`` module exposes ``run(quick: bool) -> BenchTable``.
``python -m famcli.bench`` runs them all and writes one Markdown table.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field
from typing import Callable

__all__ = ["median_seconds", "BenchTable", "BenchRow"]


def median_seconds(fn: Callable[[], object], repeat: int = 7, warmup: int = 1, min_time_s: float = 0.0) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs after ``warmup`` runs.

    With ``min_time_s`` each sample loops ``fn`` until that much time passed and
    reports the time per call (for sub-millisecond work).
    """
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        n, t0 = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= min_time_s:
                break
        samples.append(elapsed / n)
    return statistics.median(samples)


@dataclass
class BenchRow:
    case: str
    famcli: str
    reference: str = ""
    ratio: str = ""
    target: str = ""
    met: bool | None = None


@dataclass
class BenchTable:
    title: str
    rows: list[BenchRow] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def add(self, case: str, famcli: str, reference: str = "", ratio: str = "", target: str = "", met: bool | None = None) -> None:
        self.rows.append(BenchRow(case, famcli, reference, ratio, target, met))

    def markdown(self) -> str:
        lines = [f"### {self.title}", "", "| case | famcli | reference | ratio | target | met |", "|---|---|---|---|---|---|"]
        for r in self.rows:
            met = "" if r.met is None else ("yes" if r.met else "**no**")
            lines.append(f"| {r.case} | {r.famcli} | {r.reference} | {r.ratio} | {r.target} | {met} |")
        lines += [""] + [f"- {n}" for n in self.notes]
        return "\n".join(lines).rstrip() + "\n"
