"""The checks a finished reproduction passes: every table has rows, every claim a verdict, every figure is a PNG."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

__all__ = ["verify_results"]


def verify_results(out: Path) -> list[str]:
    """Check a results folder: the report exists, every table has rows, every figure is a non-blank PNG.

    Returns the problems found (empty when all is well).
    """
    import cv2

    problems = []
    report = out / "REPORT.md"
    if not report.is_file() or not (out / "REPORT.html").is_file():
        return [f"{report} or REPORT.html is missing"]
    text = report.read_text()
    for table in re.findall(r"((?:^\|.*\|\n)+)", text, flags=re.M):
        body = table.strip().splitlines()[2:]
        if not body or all(not c.strip() for row in body for c in row.strip("|").split("|")[1:]):
            problems.append(f"a table in REPORT.md has no rows: {table.splitlines()[0]}")
        for row in body:
            cells = [c.strip() for c in row.strip("|").split("|")]
            if any(c in ("", "nan", "NaN") for c in cells[1:]):
                problems.append(f"a table row in REPORT.md has empty cells: {row}")
    problems += _check_comparisons(text)
    problems += _check_first_screen(text, out)
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text)
    if not figs:
        problems.append("REPORT.md shows no figures")
    for rel in figs:
        img = cv2.imread(str(out / rel))
        if img is None:
            problems.append(f"figure {rel} is not a readable PNG")
        elif img.std() < 1.0 or _n_colours(img) < 8:
            problems.append(f"figure {rel} is blank")
    return problems


def _check_first_screen(text: str, out: Path) -> list[str]:
    """The first screen has both tallies, and the conclusions table one row per claim with a verdict."""
    problems = []
    first = "\n".join(text.splitlines()[:8])
    for word in ("**Numbers:**", "**Conclusions:**"):
        if word not in first:
            problems.append(f"the first screen of REPORT.md has no {word} tally")
    claims_file = out / "conclusions.json"
    if not claims_file.is_file():
        return problems + ["conclusions.json is missing"]
    claims = json.loads(claims_file.read_text())
    verdicts = ("reproduced", "not reproduced", "cannot tell")
    for c in claims:
        if c["verdict"] not in verdicts or f"| {c['claim']} ({c['section']}) |" not in text:
            problems.append(f"the conclusions table lacks the claim or its verdict: {c['claim']}")
    return problems


def _check_comparisons(text: str) -> list[str]:
    """Every comparison table has the thesis, famcli with its interval and an agreement, and every "no" a line under it."""
    from famcli.report.comparison import COMPARISON_HEADER

    header = "| " + " | ".join(COMPARISON_HEADER) + " |"
    problems = []
    chunks = text.split(header)
    if len(chunks) < 2:
        return ["REPORT.md has no comparison table (" + header + ")"]
    for chunk in chunks[1:]:
        lines = chunk.strip().splitlines()[1:]  # past the |---| line
        n_rows = next((i for i, l in enumerate(lines) if not l.startswith("|")), len(lines))
        rows, after = lines[:n_rows], "\n".join(lines[n_rows:]).split("\n## ")[0]
        if not rows:
            problems.append("a comparison table has no rows")
        for row in rows:
            cells = [c.strip() for c in row.strip("|").split("|")]
            if len(cells) != 4 or cells[3] not in ("yes", "no"):
                problems.append(f"a comparison row is not metric | thesis | famcli (95 % CI) | agrees?: {row}")
            elif not re.search(r"\(.+\)", cells[2]):
                problems.append(f"a comparison row has no interval (nor says one map): {row}")
            elif cells[3] == "no" and f"- **{cells[0]}** " not in after:
                problems.append(f"a disagreement has no line saying why (or unexplained): {cells[0]}")
    return problems


def _n_colours(img: np.ndarray) -> int:
    packed = (img[..., 0].astype(np.uint32) << 16) | (img[..., 1].astype(np.uint32) << 8) | img[..., 2]
    return int(np.unique(packed).size)
