"""Rewrite the generated parts of the guide from a ``make reproduce`` results folder.

``make docs-timings`` runs ``make reproduce`` and then this script, so the timings and the results
tree in docs/getting-started.md and docs/index.md are those of the run just made, never typed by
hand. A generated part sits between two markers::

    <!-- begin generated: NAME -->…<!-- end generated: NAME -->

NAME is one of :data:`RENDERERS`: ``reproduce-total`` (inline text), ``reproduce-timings`` (a
table of the steps' wall times, from ``results/checks.json``) and ``results-tree`` (the files the
run wrote). ``python docs/tools/generated.py --results DIR PAGE...`` rewrites the pages in place;
tests/test_docs.py checks that what the pages hold is in the format written here.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import re
import sys
import textwrap
from pathlib import Path

__all__ = ["RENDERERS", "MARKED", "render_total", "render_timings", "render_tree", "parse_timings",
           "parse_tree", "tree_of", "refresh"]

MARKED = re.compile(r"<!-- begin generated: (?P<name>[\w-]+) -->(?P<body>.*?)<!-- end generated: (?P=name) -->", re.S)
WIDTH = 100
# Real imagery (make reproduce DATA=…) adds steps whose names start so.
DATA_PREFIX = "real imagery"


def _seconds(value: float) -> str:
    return f"{value:.1f} s" if value < 100 else f"{value:.0f} s"


def _total(timings: dict[str, float]) -> float:
    return sum(timings.values())


def render_total(timings: dict[str, float], cpus: int) -> str:
    """``"138 s of steps on a 2-core machine"`` (the inline part of docs/index.md)."""
    return f"{_seconds(_total(timings))} of steps on a {cpus}-core machine"


def render_timings(timings: dict[str, float], cpus: int, date: str, total: float | None = None) -> str:
    """The steps' wall times as a Markdown table, with the run's date, core count and total
    (default: the sum of the steps)."""
    with_data = any(name.startswith(DATA_PREFIX) for name in timings)
    command = "make reproduce DATA=DIR" if with_data else "make reproduce"
    lines = ["", f"`{command}` on {date}, {cpus} cores:", "", "| step | wall time |", "|---|---:|"]
    lines += [f"| {name} | {_seconds(t)} |" for name, t in timings.items()]
    total = _total(timings) if total is None else total
    lines += [f"| **total** | **{_seconds(total)}** |", "", ""]
    return "\n".join(lines)


_ROW = re.compile(r"^\| (?P<name>.+?) \| (?P<t>[\d.]+) s \|$")
_TOTAL = re.compile(r"^\| \*\*total\*\* \| \*\*(?P<t>[\d.]+) s\*\* \|$")
_HEAD = re.compile(r"^`make reproduce(?: DATA=DIR)?` on (?P<date>\d{4}-\d\d-\d\d), (?P<cpus>\d+) cores:$")


def parse_timings(body: str) -> tuple[dict[str, float], int, str, float]:
    """(timings, cpus, date, total) read back from :func:`render_timings`'s table; ValueError if the
    text is not in that format."""
    head = next((m for line in body.splitlines() if (m := _HEAD.match(line))), None)
    if head is None:
        raise ValueError("no '`make reproduce` on DATE, N cores:' line")
    timings, total = {}, None
    for line in body.splitlines():
        if m := _TOTAL.match(line):
            total = float(m.group("t"))
        elif m := _ROW.match(line):
            timings[m.group("name")] = float(m.group("t"))
    if not timings or total is None:
        raise ValueError("no step rows, or no total row")
    return timings, int(head.group("cpus")), head.group("date"), total


def tree_of(results: Path) -> dict[str, list[str]]:
    """{folder relative to results (``""`` for the top): sorted file names} for every folder
    holding files; ``work/`` (the intermediate data) is listed one level deep only."""
    results = Path(results)
    tree: dict[str, list[str]] = {}
    for folder, dirs, files in os.walk(results):
        rel = Path(folder).relative_to(results).as_posix()
        rel = "" if rel == "." else rel
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        files = sorted(f for f in files if not f.startswith("."))
        if rel == "work":
            tree["work"] = sorted([d + "/" for d in dirs] + files)
            dirs[:] = []
        elif files:
            tree[rel] = files
    return tree


def _grouped(tree: dict[str, list[str]]) -> list[tuple[list[str], list[str]]]:
    """(folders, files): folders holding the same files share one entry. The top
    folder's own files come first, with no folder."""
    groups: dict[tuple[str, ...], list[str]] = {}
    out = []
    for rel, files in tree.items():
        if rel in ("", "work"):
            out.append(([rel + "/"] if rel else [], list(files)))
        else:
            groups.setdefault(tuple(files), []).append(rel + "/")
    out += [(sorted(folders), list(files)) for files, folders in groups.items()]
    return sorted(out, key=lambda item: item[0][:1])


def _wrap(words: list[str], indent: str) -> list[str]:
    return textwrap.wrap("  ".join(words), WIDTH, initial_indent=indent, subsequent_indent=indent,
                         break_on_hyphens=False, break_long_words=False)


def _render_entries(entries: list[tuple[list[str], list[str]]]) -> str:
    lines = ["", "```", "results/"]
    for folders, files in entries:
        lines += _wrap(folders, "  ")
        lines += _wrap(files, "      " if folders else "    ")
    lines += ["```", ""]
    return "\n".join(lines)


def render_tree(tree: dict[str, list[str]]) -> str:
    """The results tree as a fenced block: folders (two-space indent; folders holding the same
    files on one line), then their files on lines indented further."""
    return _render_entries(_grouped(tree))


def parse_tree(body: str) -> list[tuple[list[str], list[str]]]:
    """(folders, files) read back from :func:`render_tree`'s block; ValueError if the text is
    not in that format."""
    lines = body.strip("\n").splitlines()
    if lines[:2] != ["```", "results/"] or lines[-1] != "```":
        raise ValueError("not a ``` block starting 'results/'")
    entries: list[tuple[list[str], list[str]]] = [([], [])]
    for line in lines[2:-1]:
        words = line.split()
        if re.match(r"^  \S", line) and all(w.endswith("/") for w in words):
            if entries[-1][1] or not entries[-1][0]:  # a new entry, unless a wrapped folder line
                entries.append(([], []))
            entries[-1][0].extend(words)
        elif re.match(r"^ {4}\S|^ {6}\S", line):
            entries[-1][1].extend(words)
        else:
            raise ValueError(f"unexpected line {line!r}")
    return [e for e in entries if e[0] or e[1]]


def canonical(name: str, body: str) -> str:
    """The body as :func:`refresh` would write it from the data the body itself shows (the test's
    check that a page's generated part was written by this script and not edited by hand)."""
    if name == "reproduce-timings":
        return render_timings(*parse_timings(body))
    if name == "results-tree":
        return _render_entries(parse_tree(body))
    if name == "reproduce-total":
        if re.fullmatch(r"[\d.]+ s of steps on a \d+-core machine", body) is None:
            raise ValueError("not 'N s of steps on a K-core machine'")
        return body
    raise ValueError(f"unknown generated part {name!r}")


RENDERERS = ("reproduce-total", "reproduce-timings", "results-tree")


def refresh(text: str, results: Path) -> str:
    """``text`` with every generated part rewritten from the results folder."""
    results = Path(results)
    checks = json.loads((results / "checks.json").read_text())
    timings = {k: float(v) for k, v in checks["timings_s"].items()}
    cpus = os.cpu_count() or 1
    date = _dt.datetime.fromtimestamp((results / "checks.json").stat().st_mtime, _dt.timezone.utc).date().isoformat()
    parts = {"reproduce-total": render_total(timings, cpus), "reproduce-timings": render_timings(timings, cpus, date),
             "results-tree": render_tree(tree_of(results))}

    def sub(m: re.Match) -> str:
        name = m.group("name")
        if name not in parts:
            raise SystemExit(f"Error: unknown generated part {name!r} (known: {', '.join(RENDERERS)})")
        return f"<!-- begin generated: {name} -->{parts[name]}<!-- end generated: {name} -->"

    return MARKED.sub(sub, text)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--results", type=Path, default=Path("results"))
    p.add_argument("pages", nargs="+", type=Path)
    args = p.parse_args(argv)
    if not (args.results / "checks.json").is_file():
        raise SystemExit(f"Error: {args.results}/checks.json not found: run make reproduce first")
    for page in args.pages:
        text = page.read_text()
        new = refresh(text, args.results)
        if new != text:
            page.write_text(new)
            print(f"updated {page}", file=sys.stderr)


if __name__ == "__main__":
    main()
