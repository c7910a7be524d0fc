"""The user guide's examples run, and its usage lines agree with the commands' --help.

Convention (stated at the top of docs/commands.md):

* a block fenced ```console is a terminal session that this test runs: each line starting with
  ``$ `` is a command (a trailing ``\\`` continues it on the next line); every other line is pasted
  output and is never run;
* a page's commands run with bash, in order, in a fresh working folder prepared by
  tests/docs_data.py (a tiny rendered recording, ``arena/``, ``textons.npz``, ``route-*/`` …,
  except what the page itself creates) with nothing beside it: real data comes only from the
  page's own ``famcli datasets fetch NAME``, which finds the catalogue's files in ``$FAMCLI_CACHE``
  (filled once from the team's copy with ``--from``, so nothing is downloaded);
  ``cd DIR`` and ``export NAME=VALUE`` (VALUE as bash expands it, e.g. ``$(famcli datasets fetch
  NAME)``) carry on to the page's later commands;
* a command must exit 0, unless an output line pasted under it starts with ``Error:``: then it must
  exit non-zero, without a traceback, and its last stderr line must be that line (``…`` in the
  pasted line stands for anything);
* in a block preceded by the line ``<!-- docs-test: exact -->`` (real data, deterministic output),
  what each command other than famcli itself prints (``cat``, ``head`` …: file contents) must be the
  pasted output, compared word by word (so column layout does not matter);
* a page holding ``<!-- docs-test: after OTHER.md -->`` runs OTHER.md's commands first, in the same
  folder (its example continues that page's);
* plain ``` blocks (synopses, file contents, outputs of full-size runs) are never run.
* a ```c block whose first line is a comment naming its file (``/* famcli_homing.c: …``) is C that
  tests/test_export_builds.py writes to that file and compiles (docs/export-c.md's autopilot module);
  other ```c blocks (fragments) are not compiled.

Beyond the exit status, a page listed in ``PAGE_NUMBERS`` has one number of its run's output checked
against a value worked out without famcli (grid arithmetic, tests/reference.py, numpy on the file).
"""

from __future__ import annotations

import ast
import json
import glob
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import click
import numpy as np
import pytest

from conftest import ROOT, run_cli
from docs_data import GRID, HEADINGS, build_docs_base, docs_env, prepare_page_folder
import reference as ref

DOCS = ROOT / "docs"
FENCE = re.compile(r"^(\s*)```(\S*)")


@dataclass
class Command:
    text: str
    line: int
    output: list[str] = field(default_factory=list)
    exact: bool = False  # in a block marked <!-- docs-test: exact -->


EXACT = re.compile(r"<!--\s*docs-test:\s*exact\s*-->")


def console_commands(markdown: str) -> list[Command]:
    """The commands of every ```console block of a page, in order, with their pasted output."""
    commands: list[Command] = []
    in_block, lang, indent, continuing, exact, previous, block_start = False, "", "", False, False, "", 0
    for number, raw in enumerate(markdown.splitlines(), 1):
        fence = FENCE.match(raw)
        if fence:
            if not in_block:
                in_block, indent, lang = True, fence.group(1), fence.group(2)
                exact = EXACT.fullmatch(previous.strip()) is not None
                block_start = len(commands)
            else:
                in_block, continuing = False, False
            previous = raw
            continue
        previous = raw
        if not in_block or lang != "console":
            continue
        line = raw[len(indent):] if raw.startswith(indent) else raw.lstrip()
        if continuing:
            commands[-1].text += "\n" + line
        elif line.startswith("$ "):
            commands.append(Command(line[2:], number, exact=exact))
        elif len(commands) > block_start:  # output of this block's latest command
            commands[-1].output.append(line)
        continuing = (continuing or line.startswith("$ ")) and line.rstrip().endswith("\\")
    return commands


def plain_blocks(markdown: str) -> list[list[str]]:
    """The lines of every block fenced with a bare ```."""
    blocks, current, in_block = [], None, False
    for raw in markdown.splitlines():
        fence = FENCE.match(raw)
        if fence:
            if not in_block:
                in_block, current = True, ([] if fence.group(2) == "" else None)
            else:
                in_block = False
                if current is not None:
                    blocks.append(current)
            continue
        if in_block and current is not None:
            current.append(raw.strip())
    return blocks


def _created_names(commands: list[Command]) -> set[str]:
    """Paths (relative to the working folder) the page's commands write with -o/--output, following
    its ``cd``s, so that the prepared copies of those are left out."""
    names, cwd = set(), ""
    for cmd in commands:
        try:
            words = shlex.split(cmd.text.replace("\\\n", " "), comments=True)
        except ValueError:
            continue
        if words[:1] == ["cd"] and len(words) == 2:
            cwd = os.path.normpath(os.path.join(cwd, words[1]))
            continue
        for flag, value in zip(words, words[1:]):
            if flag in ("-o", "--output", "--out") and not value.startswith("/"):
                rel = os.path.normpath(os.path.join(cwd, value))
                if not rel.startswith(".."):
                    names.add(rel)
    return names


def _error_pattern(line: str) -> re.Pattern:
    return re.compile("".join(".*" if part == "…" else re.escape(part) for part in re.split("(…)", line.strip())) + "$")


def python_blocks(markdown: str) -> list[tuple[int, str]]:
    """The ```python blocks of a page, in order: (line of the opening fence, code)."""
    blocks, current, start = [], None, 0
    for number, raw in enumerate(markdown.splitlines(), 1):
        if current is None and raw.strip() == "```python":
            current, start = [], number
        elif current is not None and raw.strip() == "```":
            blocks.append((start, "\n".join(current) + "\n"))
            current = None
        elif current is not None:
            current.append(raw)
    return blocks


PAGES = sorted(p.name for p in DOCS.glob("*.md") if console_commands(p.read_text()) or python_blocks(p.read_text()))


@pytest.fixture(scope="session")
def docs_base(tmp_path_factory, shared_datasets) -> Path:
    return build_docs_base(tmp_path_factory.mktemp("docs-base"), shared_datasets)


AFTER = re.compile(r"<!--\s*docs-test:\s*after\s+([\w.-]+\.md)\s*-->")


def page_commands(page: str, text: str | None = None, _seen: tuple[str, ...] = ()) -> list[Command]:
    """A page's console commands, preceded by those of the pages it names in
    ``<!-- docs-test: after OTHER.md -->`` (an example that continues another page's)."""
    text = (DOCS / page).read_text() if text is None else text
    commands: list[Command] = []
    for other in AFTER.findall(text):
        assert other not in _seen + (page,), f"{page}: circular docs-test: after {other}"
        commands += page_commands(other, _seen=_seen + (page,))
    return commands + console_commands(text)


#: ``<!-- docs-test: creates NAME -->``: a python block of the page writes NAME (left out of the copies).
CREATES = re.compile(r"<!--\s*docs-test:\s*creates\s+([\w./-]+)\s*-->")


def _run_python(page: str, line: int, code: str, cwd: Path, env: dict[str, str], namespace: dict) -> str | None:
    """Run one python block in ``cwd`` with the docs' environment, in the page's namespace (one session per
    page, as a notebook runs its cells); returns the problem (a traceback) or None."""
    saved_cwd, saved_env = os.getcwd(), dict(os.environ)
    try:
        os.chdir(cwd)
        os.environ.update(env)
        exec(compile(code, f"{page}:{line}", "exec"), namespace)
    except Exception:  # noqa: BLE001 — the page's problem, reported with its traceback
        import traceback

        return f"{page}:{line}: python block failed\n{traceback.format_exc()[-3000:]}"
    finally:
        os.chdir(saved_cwd)
        os.environ.clear()
        os.environ.update(saved_env)
        import matplotlib.pyplot as plt

        plt.close("all")
    return None


def _run_page(page: str, base: Path, root: Path, text: str | None = None) -> list[str]:
    """Run a page's console commands and its python blocks, in the page's order; returns the problems found
    (empty when all is well)."""
    own_text = (DOCS / page).read_text() if text is None else text
    commands = page_commands(page, text)
    own_from = len(commands) - len(console_commands(own_text))  # commands before are other pages' (after …)
    blocks = python_blocks(own_text)
    work = prepare_page_folder(base, root, _created_names(commands) | set(CREATES.findall(own_text)))
    cwd, env, problems = work, docs_env(root), []
    namespace: dict = {"__name__": "__docs__"}

    def run_python_before(line: float) -> bool:
        while blocks and blocks[0][0] < line:
            problem = _run_python(page, *blocks.pop(0), cwd, env, namespace)
            if problem:
                problems.append(problem)
                return False
        return True

    for k, cmd in enumerate(commands):
        if k >= own_from and not run_python_before(cmd.line):
            return problems
        where = f"{page}:{cmd.line}: $ {cmd.text}"
        if m := re.fullmatch(r"cd\s+(\S+)", cmd.text.strip()):
            cwd = (cwd / m.group(1)).resolve()
            if not cwd.is_dir():
                return problems + [f"{where}: no folder {cwd}"]
            continue
        if m := re.fullmatch(r"export\s+(\w+)=(.*)", cmd.text.strip()):
            code, value, stderr = _run(f"printf %s {m.group(2)}", cwd, env)
            if code != 0 or "Traceback" in stderr:
                problems.append(f"{where}: exit {code}\n{stderr[-2000:]}")
            env[m.group(1)] = value
            continue
        code, stdout, stderr = _run(cmd.text, cwd, env)
        if cmd.exact and not cmd.text.startswith("famcli ") and stdout.split() != "\n".join(cmd.output).split():
            problems.append(f"{where}: the page shows\n" + "\n".join(cmd.output) + f"\nbut it printed\n{stdout}")
        expected_errors = [l for l in cmd.output if l.startswith("Error: ")]
        err_lines = [l for l in stderr.splitlines() if l.strip()]
        if "Traceback" in stderr:
            problems.append(f"{where}: traceback\n{stderr}")
        elif expected_errors:
            if code == 0:
                problems.append(f"{where}: exited 0, the page shows {expected_errors[-1]!r}")
            elif not err_lines or not _error_pattern(expected_errors[-1]).match(err_lines[-1]):
                problems.append(f"{where}: the page shows {expected_errors[-1]!r}, famcli said "
                                f"{err_lines[-1] if err_lines else '(nothing)'!r}")
        elif code != 0:
            problems.append(f"{where}: exit {code}\n{stderr[-2000:]}")
    run_python_before(float("inf"))
    return problems


_SHELL = re.compile(r"[|;&<>$`(){}\\\n]|^\w+=|^time\b")
_FAMCLI_SUBST = re.compile(r"\$\((famcli [^$`()|;&<>\\\n]*)\)")
_VARIABLE = re.compile(r"\$(?:(\w+)|\{(\w+)\})")


def _expand(text: str, cwd: Path, env: dict[str, str]) -> str | None:
    """``text`` with ``$(famcli …)`` (run in-process) and ``$NAME``/``${NAME}`` replaced, as bash
    would replace them unquoted; None where that takes a real shell (quotes, other commands …)."""
    def famcli_output(m: re.Match) -> str:
        code, stdout, _ = _run(m.group(1), cwd, env)
        if code != 0:
            raise LookupError
        return " ".join(stdout.split())

    if "'" in text or '"' in text:
        return None
    try:
        text = _FAMCLI_SUBST.sub(famcli_output, text)
    except LookupError:
        return None
    text = _VARIABLE.sub(lambda m: " ".join(env.get(m.group(1) or m.group(2), "").split()), text)
    return None if _SHELL.search(text) else text


def _run(text: str, cwd: Path, env: dict[str, str]) -> tuple[int, str, str]:
    """Run one command line: (exit status, stdout, stderr).

    A plain ``famcli …`` line (no pipes, redirections …; continued over lines or not; ``$(famcli …)`` and
    ``$NAME`` are expanded first) runs in-process through the real entry point, as conftest's ``cli`` does, which saves a
    Python start-up per command; its globs are expanded as bash would. So does ``printf %s WORDS``
    (how the runner evaluates ``export NAME=VALUE``). Anything else runs with bash.
    """
    if "'" not in text and '"' not in text:  # a continued line, as bash reads it: each backslash-newline dropped
        text = text.replace("\\\n", "")
    expanded = _expand(text, cwd, env) if "$" in text else text
    if expanded is not None and expanded.startswith("printf %s "):
        return 0, " ".join(expanded.split()[2:]), ""
    if expanded is not None and expanded.startswith("famcli "):
        text = expanded
    if text.startswith("famcli ") and not _SHELL.search(text):
        words = shlex.split(text, comments=True)[1:]
        argv = []
        for word in words:
            matches = sorted(glob.glob(word, root_dir=cwd)) if glob.has_magic(word) else []
            argv += matches or [word]
        saved_env, saved_cwd = dict(os.environ), os.getcwd()
        os.environ.clear()
        os.environ.update(env)
        os.chdir(cwd)
        try:
            result = run_cli(*argv)
        finally:
            os.chdir(saved_cwd)
            os.environ.clear()
            os.environ.update(saved_env)
        return result.exit_code, result.stdout, result.stderr
    proc = subprocess.run(["bash", "-c", text], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
@pytest.mark.parametrize("page", PAGES)
def test_console_examples_run(page, docs_base, tmp_path, shared_datasets):
    problems = _run_page(page, docs_base, tmp_path)
    assert not problems, "\n".join(problems)
    if page in PAGE_NUMBERS:  # the run's outputs, not only its exit status
        PAGE_NUMBERS[page](tmp_path / "work", page_commands(page), shared_datasets)


# --- one number per page, against a value worked out without famcli ------------------------------
# Each check reads the page's own example (the command it names must still be there, with the
# options it reads) and the files that run wrote, so a changed example cannot silently stop checking.

def _example(commands: list[Command], prefix: str) -> list[str]:
    """The words of the page's first command starting with ``prefix``."""
    for cmd in commands:
        if cmd.text.startswith(prefix):
            return shlex.split(cmd.text.replace("\\\n", " "), comments=True)
    raise AssertionError(f"the page has no `{prefix} …` example any more: update PAGE_NUMBERS")


def _option(words: list[str], name: str) -> str:
    assert name in words, f"the example `{' '.join(words)}` has no {name}: update PAGE_NUMBERS"
    return words[words.index(name) + 1]


def _csv_rows(path: Path) -> list[dict[str, str]]:
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _metric(table_csv: Path, metric: str, column: str) -> float:
    return float(next(r[column] for r in _csv_rows(table_csv) if r["metric"] == metric))


def _rotation_boa(work, commands, _data):
    # BoA average of the raw images: the thesis's walk (tests/reference.py) on the run's own curves
    out = work / _option(_example(commands, "famcli analyze rotation"), "-o")
    rows = [r for r in _csv_rows(out / "curves.csv") if r["representation"] == "raw" and r["smoothing_span_deg"] == "0"]
    boas = []
    for place in sorted({r["place"] for r in rows}):
        curve = sorted((float(r["heading_deg"]), float(r["familiarity"]), r["trained"] == "True")
                       for r in rows if r["place"] == place)
        trained = [i for i, (_, _, t) in enumerate(curve) if t]
        assert len(trained) == 1, (place, trained)
        boas.append(100 * ref.boa_walk([f for _, f, _ in curve], trained[0])[0])
    assert len(boas) == GRID * GRID
    assert _metric(out / "table.csv", "BoA average [%]", "raw") == pytest.approx(ref.mean(boas), abs=1e-9)


def _translation_optima(work, commands, _data):
    # local optima of the raw map: strict maxima over the 8-neighbourhood, counted from map.csv
    out = work / _option(_example(commands, "famcli analyze translation"), "-o")
    rows = [r for r in _csv_rows(out / "map.csv") if r["representation"] == "raw"]
    xs, ys = sorted({float(r["x"]) for r in rows}), sorted({float(r["y"]) for r in rows})
    assert len(rows) == len(xs) * len(ys) == 9  # the prepared 3×3 translation grid
    neighbours = ref.grid_neighbour_lists([xs.index(float(r["x"])) for r in rows], [ys.index(float(r["y"])) for r in rows])
    optima = ref.local_optima([float(r["familiarity"]) for r in rows], neighbours)
    assert _metric(out / "table.csv", "Number of local optima", "raw") == sum(optima)


def _memory_size(work, commands, _data):
    # a perfect memory stores one w·h vector per kept frame: (360°/step / every) views of one place
    pano = _example(commands, "famcli extract panorama")
    words = _example(commands, "famcli build-memory")
    width, height = map(int, _option(words, "--raw-size").split("x"))
    views = 360 // int(_option(pano, "--step")) // int(_option(words, "--every"))
    with np.load(work / _option(words, "-o")) as npz:
        assert npz["vectors"].shape == (views, width * height)


def _info_frames(work, commands, data):
    # the merged dataset holds every image of the two BoB example databases, counted on disk
    images = sum(len(list((data / "bob-example-databases" / name).glob("*.png")))
                 for name in ("example_grid", "example_route"))
    merged = _option(_example(commands, "famcli datasets merge"), "-o")
    assert len(_csv_rows(work / merged / "frames.csv")) == images == 7


def _fetched_bytes(work, commands, data):
    # importing with --from copies the team's file byte for byte
    import hashlib

    cache = _option(_example(commands, "famcli -q datasets fetch lebombo --from"), "--cache")
    copied = (work / cache).rglob("lebombo_1k.hdr")
    originals = list(data.rglob("lebombo_1k.hdr"))
    assert len(originals) == 1
    digest = [hashlib.sha256(p.read_bytes()).hexdigest() for p in [*copied, originals[0]]]
    assert len(digest) == 2 and digest[0] == digest[1]


def _homing_path(work, commands, _data):
    # an agent moving at speed v, deciding at rate f, covers v·steps/f: measured on its own trajectory
    out = work / _option(_example(commands, "famcli simulate homing"), "-o")
    homing = json.loads((out / "run.json").read_text())["parameters"]["homing"]
    trials = _csv_rows(out / "trials.csv")
    trajectory = _csv_rows(out / "trajectories.csv")
    assert len(trials) == 6  # three representations × both memories
    for trial in trials:
        key = (trial["trial"], trial["representation"], trial["memory"])
        xy = [(float(r["x"]), float(r["y"])) for r in trajectory if (r["trial"], r["representation"], r["memory"]) == key]
        walked = sum(float(np.hypot(b[0] - a[0], b[1] - a[1])) for a, b in zip(xy, xy[1:]))
        expected = homing["speed_m_s"] * (len(xy) - 1) / homing["rate_hz"]
        assert walked == pytest.approx(expected, abs=1e-3), key
        assert float(trial["path_length_m"]) == pytest.approx(expected, abs=0.01), key


def _arena_frames(work, commands, _data):
    # a rotation recording of GRID × GRID places turned through HEADINGS views each
    out = work / "rec" / _option(_example(commands, "famcli -q extract video"), "-o")
    rows = _csv_rows(out / "frames.csv")
    assert len(rows) == GRID * GRID * HEADINGS
    assert len({r["place"] for r in rows}) == GRID * GRID


def _sweep_rows(work, commands, _data):
    # one table row per point of the grid and metric of the rotation table (7 of them)
    words = _example(commands, "famcli sweep")
    name, values = _option(words, "--param").split("=", 1)
    values = values.split(",")
    rows = _csv_rows(work / _option(words, "-o") / "table.csv")
    assert [r[name] for r in rows] == [v for v in values for _ in range(7)]
    assert sorted({int(r["point"]) for r in rows}) == list(range(len(values)))


def _texton_shape(work, commands, _data):
    # K textons of patch² gray values; K and the patch as the page's own output states them
    words = _example(commands, "famcli train-textons")
    stated = next(line for cmd in commands if cmd.text.startswith("famcli train-textons") for line in cmd.output
                  if line.startswith("wrote "))
    k, patch = map(int, re.search(r"\((\d+) textons of (\d+)x\2", stated).groups())
    with np.load(work / _option(words, "-o")) as npz:
        assert npz["textons"].shape == (k, patch * patch)


PAGE_NUMBERS = {
    "analyze-rotation.md": _rotation_boa,
    "analyze-translation.md": _translation_optima,
    "build-memory.md": _memory_size,
    "datasets-info.md": _info_frames,
    "datasets.md": _fetched_bytes,
    "homing.md": _homing_path,
    "render.md": _arena_frames,
    "sweep.md": _sweep_rows,
    "train-textons.md": _texton_shape,
}


def test_page_numbers_are_for_run_pages():
    assert set(PAGE_NUMBERS) <= set(PAGES)


def test_runner_reports_failures_and_wrong_errors(docs_base, tmp_path):
    page = """```console
$ export ROUTE=$(famcli datasets fetch bob-example-route)
$ famcli -q extract images $ROUTE -o r
$ famcli extract images ${ROUTE} -o r
Error: r already exists (use --overwrite to replace it)
$ famcli extract images "$ROUTE" -o r
Error: r is in the way
$ famcli datasets info r | grep -q 'frames     3'
$ famcli datasets info no-such-dataset
$ cd r
$ test -f frames.csv
```

<!-- docs-test: exact -->
```console
$ cut -d, -f1-3 frames.csv
file,sequence,index
frames/image_00000.png,example_route,0
frames/image_00001.png,example_route,1
frames/image_00002.png,example_route,2
$ cut -d, -f1 frames.csv | tail -1
frames/image_00009.png
```
"""
    problems = _run_page("sample.md", docs_base, tmp_path, text=page)
    # the right error, the piped check and the right file content pass; the wrong error text, the
    # failing command and the wrong content are reported
    assert len(problems) == 3, problems
    assert "the page shows 'Error: r is in the way', famcli said 'Error: r already exists" in problems[0]
    assert "datasets info no-such-dataset: exit 1" in problems[1]
    assert "tail -1: the page shows\nframes/image_00009.png\nbut it printed\nframes/image_00002.png" in problems[2]
    assert (tmp_path / "work" / "r" / "frames.csv").is_file()


# --- the parser itself, on a hand-made page --------------------------------------------------------

SAMPLE = """\
```
famcli extract video VIDEO -o OUT
```

```console
$ famcli extract images data/x -o r \\
    --gray
r: 3 frames
$ famcli extract images data/y -o r
Error: r already exists (use --overwrite to replace it)
$ cat r/frames.csv
file,sequence
```

```python
$ not a command
```
"""


def test_runner_runs_python_blocks_in_page_order(docs_base, tmp_path):
    """A python block runs before the console commands below it (the file it writes is there for `cat`),
    the page's blocks share one namespace, and a failing block is a problem with its page and traceback."""
    text = ("```python\nword = 'familiar'\nopen('made.txt', 'w').write(word)\n```\n\n"
            "<!-- docs-test: exact -->\n```console\n$ cat made.txt\nfamiliar\n```\n\n"
            "```python\nassert word == 'familiar'\nraise ValueError('boom')\n```\n")
    problems = _run_page("x.md", docs_base, tmp_path, text=text)
    assert len(problems) == 1, problems
    assert problems[0].startswith("x.md:12: python block failed") and "ValueError: boom" in problems[0]


def test_console_parser_finds_commands_outputs_and_continuations():
    cmds = console_commands(SAMPLE)
    assert [c.text for c in cmds] == ["famcli extract images data/x -o r \\\n    --gray",
                                      "famcli extract images data/y -o r", "cat r/frames.csv"]
    assert [c.output for c in cmds] == [["r: 3 frames"], ["Error: r already exists (use --overwrite to replace it)"],
                                        ["file,sequence"]]
    assert [c.line for c in cmds] == [6, 9, 11]
    assert plain_blocks(SAMPLE) == [["famcli extract video VIDEO -o OUT"]]
    assert not any(c.exact for c in cmds)
    marked = console_commands("<!-- docs-test: exact -->\n```console\nstray\n$ cat a\nx\n```\n```console\n$ cat b\n```")
    assert [(c.text, c.output, c.exact) for c in marked] == [("cat a", ["x"], True), ("cat b", [], False)]
    assert _created_names(cmds) == {"r"}
    assert _created_names([Command("cd rec", 1), Command("famcli extract bag b -o route -q", 2),
                           Command("famcli x -o ../top.npz", 3)]) == {"rec/route", "top.npz"}


def test_after_directive_prepends_the_other_page(tmp_path):
    text = "<!-- docs-test: after extract-bag.md -->\n```console\n$ famcli datasets info walk_ds\n```\n"
    cmds = page_commands("x.md", text)
    assert [c.text for c in cmds] == [c.text for c in console_commands((DOCS / "extract-bag.md").read_text())] + \
        ["famcli datasets info walk_ds"]


def test_error_pattern_matches_placeholders():
    pat = _error_pattern("Error: …/tractor-route1: 3 of 3 images are missing")
    assert pat.match("Error: ../shared/datasets/bob/tractor-route1: 3 of 3 images are missing")
    assert not pat.match("Error: x: 2 of 3 images are missing")


# --- every command's --help, and the pages' usage lines --------------------------------------------

def _command_tree() -> dict[tuple[str, ...], click.Command]:
    from famcli.cli.main import cli

    tree: dict[tuple[str, ...], click.Command] = {}

    def walk(cmd: click.Command, path: tuple[str, ...]) -> None:
        tree[path] = cmd
        if isinstance(cmd, click.Group):
            ctx = click.Context(cmd)
            for name in cmd.list_commands(ctx):
                walk(cmd.get_command(ctx, name), path + (name,))

    walk(cli, ())
    return tree


TREE = _command_tree()
LEAVES = sorted(p for p, c in TREE.items() if p and not isinstance(c, click.Group))
OPTION = re.compile(r"(?:^|(?<=[\s\[|(]))(--?[A-Za-z][\w-]*)")


@pytest.fixture(scope="module")
def help_texts() -> dict[tuple[str, ...], str]:
    texts = {}
    for path in TREE:
        result = run_cli(*path, "--help")
        assert result.exit_code == 0, (path, result.stderr)
        assert result.stdout.startswith(f"Usage: famcli {' '.join(path)}".rstrip()), (path, result.stdout[:200])
        texts[path] = result.stdout
    return texts


def test_every_command_has_help(help_texts):
    # the known surface of docs/architecture.md §7 is there, and every group lists its subcommands in its help
    for path in [("extract", "video"), ("extract", "bag"), ("extract", "panorama"), ("extract", "images"),
                 ("datasets", "render"), ("datasets", "info"), ("train-textons",), ("build-memory",),
                 ("score",), ("analyze", "rotation"), ("analyze", "translation"), ("simulate", "homing"),
                 ("sweep",)]:
        assert path in help_texts, path
    for path, cmd in TREE.items():
        if isinstance(cmd, click.Group):
            for name in cmd.list_commands(click.Context(cmd)):
                assert re.search(rf"^\s+{re.escape(name)}\b", help_texts[path], re.M), (path, name)


def _usage_lines() -> list[tuple[str, tuple[str, ...], str]]:
    """(page, command path, synopsis text) for each synopsis in a page's bare ``` blocks."""
    found = []
    for page in sorted(DOCS.glob("*.md")):
        for block in plain_blocks(page.read_text()):
            if not block or not block[0].startswith("famcli "):
                continue
            current = None
            for line in block:
                if line.startswith("famcli "):
                    words = line.split()[1:]
                    path: tuple[str, ...] = ()
                    while words and path + (words[0],) in TREE:
                        path, words = path + (words[0],), words[1:]
                    current = [page.name, path, " ".join(words)]
                    found.append(current)
                elif current is not None and line:
                    current[2] += " " + line
            break  # the page's first synopsis block is its usage
    return [tuple(f) for f in found]


USAGES = _usage_lines()


def test_usage_lines_found():
    pages = {u[0] for u in USAGES}
    for page in ("extract-video.md", "extract-bag.md", "render.md", "analyze-rotation.md", "sweep.md"):
        assert page in pages


@pytest.mark.parametrize("page,path,synopsis", USAGES, ids=[f"{u[0]}:{' '.join(u[1])}" for u in USAGES])
def test_usage_line_options_exist(page, path, synopsis, help_texts):
    assert path and path in help_texts, f"{page}: the usage line names no famcli command: {synopsis}"
    listed = set(OPTION.findall(help_texts[path]))
    named = set(OPTION.findall(_INNER_FAMCLI.sub("PATHS", synopsis)))
    assert named <= listed, f"{page}: `famcli {' '.join(path)}` --help does not list {sorted(named - listed)}"


# these pages' synopses list every option --help lists (the shared model options grew with docs/architecture.md §7;
# a synopsis that misses one hides it from the reader). A page may give a command in several forms
# (extract bag's --list), so the options of all its synopses of that command count together.
COMPLETE_SYNOPSES = (
    ("analyze-rotation.md", ("analyze", "rotation")), ("analyze-translation.md", ("analyze", "translation")),
    ("analyze-route.md", ("analyze", "route")), ("build-memory.md", ("build-memory",)), ("score.md", ("score",)),
    ("extract-bag.md", ("extract", "bag")), ("extract-video.md", ("extract", "video")),
    ("extract-panorama.md", ("extract", "panorama")), ("extract-images.md", ("extract", "images")),
    ("homing.md", ("simulate", "route")), ("train-textons.md", ("train-textons",)),
    ("homing.md", ("simulate", "homing")), ("bob.md", ("extract", "bob")), ("bob.md", ("datasets", "import-bob")),
    ("sweep.md", ("sweep",)), ("render.md", ("datasets", "render")), ("export-c.md", ("export", "c")),
)


@pytest.mark.parametrize("page,path", COMPLETE_SYNOPSES, ids=[f"{p}:{' '.join(c)}" for p, c in COMPLETE_SYNOPSES])
def test_model_command_synopsis_lists_every_option(page, path, help_texts):
    synopses = [synopsis for p, c, synopsis in USAGES if (p, c) == (page, path)]
    assert synopses, f"{page}: no synopsis of famcli {' '.join(path)}"
    named = set(OPTION.findall(" ".join(synopses)))
    for pair in re.findall(r"(-\w), (--[\w-]+)", help_texts[path]):  # -o or --output: either spelling
        if named & set(pair):
            named |= set(pair)
    # the command's own options (its Options section), not flags its description's examples pass on
    # (sweep's example names analyze's --representations); the run options every command takes are
    # documented once (docs/terminal.md), not in each synopsis
    own = help_texts[path].split("\nOptions:\n", 1)[-1]
    listed = set(OPTION.findall(own)) - {"-h", "--help", "-q", "--quiet", "-v", "--verbose"}
    missing = sorted(listed - named)
    assert not missing, f"{page}: the synopsis of famcli {' '.join(path)} does not list {missing}"


def test_commands_page_links_every_command():
    text = (DOCS / "commands.md").read_text()
    for path in LEAVES:
        assert f"famcli {' '.join(path)}" in text, f"docs/commands.md does not list famcli {' '.join(path)}"
    for link in re.findall(r"\]\(([\w.-]+\.md)(?:#[\w-]*)?\)", text):
        assert (DOCS / link).is_file(), link


def test_guide_links_resolve():
    for page in ("index.md", "getting-started.md", "troubleshooting.md", "commands.md"):
        for link in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", (DOCS / page).read_text()):
            if "://" not in link:
                assert (DOCS / link).exists() or link == "performance.md", (page, link)


# --- docs/troubleshooting.md: every message in its tables is one famcli can print ------------------

_KINDS = {"InputError", "DatasetError", "OutputExistsError", "OutputError", "FamcliError", "BadParameter", "UsageError"}


def _placeholder(node) -> str:
    return "<" + ast.unparse(node) + ">"


def _render(node) -> str:
    """A message expression as text, with ``<expr>`` where a value is filled in at run time."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else _placeholder(v.value) for v in node.values)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _render(node.left) + _render(node.right)
    return _placeholder(node)


def famcli_messages() -> list[str]:
    """Every ``Error: …`` / ``Warning: …`` template in famcli/, read from the source with ``ast``.

    Errors: the first argument of every ``raise InputError/DatasetError/…(…)`` and click
    ``BadParameter``/``UsageError``, prefixed as the entry point prints them; warnings: string
    arguments starting ``Warning:`` and the messages passed to ``famcli.infra.progress.warn`` or the video reader's ``_warn``.
    """
    messages = []
    for path in sorted((ROOT / "famcli").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call):
                func = node.exc.func
                name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
                if name in _KINDS and node.exc.args:
                    # click prefixes a BadParameter with the option it belongs to
                    prefix = "Error: Invalid value<param>: " if name == "BadParameter" else "Error: "
                    messages.append(prefix + _render(node.exc.args[0]))
                elif name == "ParameterError" and len(node.exc.args) > 1:  # (param, message)
                    messages.append("Error: " + _render(node.exc.args[1]))
            elif (isinstance(node, ast.Call) and getattr(node.func, "id", "") == "warn_once" and len(node.args) > 1
                  and isinstance(node.args[1], (ast.Constant, ast.JoinedStr))):  # famcli.infra.progress.warn_once(key, message)
                messages.append("Warning: " + _render(node.args[1]))
            elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], (ast.Constant, ast.JoinedStr)):
                text = _render(node.args[0])
                func = node.func
                if getattr(func, "id", "") in ("_warn", "warn"):  # the video reader's and famcli.infra.progress.warn
                    messages.append("Warning: " + text)
                elif text.startswith(("Warning: ", "Error: ")):
                    messages.append(text)
    # a library parameter written `name` is shown as its option by the CLI: any text here
    return [re.sub(r"`(\w+)`", r"<\1>", m) for m in messages]


def _wild(text: str, placeholder: str) -> re.Pattern:
    parts = re.split(f"({placeholder}|…)", text)
    return re.compile("".join(".*" if i % 2 else re.escape(p) for i, p in enumerate(parts)), re.S)


def _documented(doc: str, templates: list[str]) -> bool:
    """A documented message is an instance of a template, or a template an instance of it.

    Placeholders (``<…>`` in the code's templates and in the page) and ``…`` stand for any text.
    """
    doc_re = _wild(doc, r"<[^<>`]*>")
    return any(_wild(t, r"<[^<>]*>").fullmatch(doc) or doc_re.fullmatch(t) for t in templates)


def test_troubleshooting_messages_exist_in_the_code():
    templates = famcli_messages()
    # the extraction itself: hand-checked templates from famcli/infra/atomic.py and famcli/sources/video.py
    assert "Error: <target> already exists (use <overwrite> to replace it)" in templates
    assert any(t.startswith("Warning: <p>: decoded <stats['decoded']> of the <stats['announced']> frames") for t in templates)
    assert len(templates) > 250
    rows = [l for l in (DOCS / "troubleshooting.md").read_text().splitlines() if l.startswith("| `")]  # table rows
    code = r"``((?:Error|Warning): .+?)``|`((?:Error|Warning): [^`]+)`"  # ``…`` spans may hold a backtick
    documented = [a or b for row in rows for a, b in re.findall(code, row.split(" | ")[0])]
    assert "Error: step `famcli …` failed: <its error>" in documented
    assert len(documented) > 200
    unknown = [m for m in documented if not _documented(m, templates)]
    assert not unknown, "docs/troubleshooting.md shows messages famcli does not print:\n" + "\n".join(unknown)


def test_documented_message_matching():
    templates = ["Error: <path>: row <row_no>, column '<col>': <text!r> is not a number", "Error: <what> dataset not found: <p>"]
    assert _documented("Error: <path>: row <i>, column '<col>': <text> is not a number", templates)
    assert _documented("Error: TRAIN dataset not found: <path>", templates)
    assert not _documented("Error: <path>: column <i> is empty", templates)
    assert not _documented("Error: dataset not found", templates)


# --- every famcli command line anywhere in the docs names options the command has ------------------

_GLOBAL = {"-q", "--quiet", "--debug", "--version", "-h", "--help"}


def _example_lines() -> list[tuple[str, int, str]]:
    """(page, line, text) of every ``famcli …`` line in the pages' fenced blocks (run or not), with
    ``\\`` continuations joined and a leading ``$ ``, ``time`` or ``NAME=VALUE`` removed."""
    found = []
    for page in sorted(DOCS.glob("*.md")):
        in_block, lang, pending = False, "", None
        for number, raw in enumerate(page.read_text().splitlines(), 1):
            fence = FENCE.match(raw)
            if fence:
                in_block, lang, pending = (not in_block), fence.group(2), None
                continue
            if not in_block or lang in ("python", "json", "yaml"):
                continue
            line = raw.strip()
            if pending is not None:
                pending[2] += " " + line.rstrip("\\")
            else:
                text = re.sub(r"^(\$ )?(time )?(\w+=\S+ )*", "", line)
                if not text.startswith("famcli "):
                    continue
                pending = [page.name, number, text.rstrip("\\")]
                found.append(pending)
            if not line.endswith("\\"):
                pending = None
    return [tuple(f) for f in found]


EXAMPLES = _example_lines()


_INNER_FAMCLI = re.compile(r"\$\((famcli [^()]*)\)")


def _unknown_options(text: str, help_texts) -> tuple[tuple[str, ...], list[str]]:
    inner_unknown = []
    for inner_text in _INNER_FAMCLI.findall(text):  # $(famcli …) inside the line: a command of its own
        inner_path, unknown = _unknown_options(inner_text, help_texts)
        inner_unknown += [f"{' '.join(inner_path)} {o}" for o in unknown]
    text = _INNER_FAMCLI.sub("PATHS", text)
    words = re.split(r"\s\|\s", text.split("#", 1)[0], maxsplit=1)[0].split()  # the famcli part of a pipeline
    words = [w for w in words[1:] if w not in _GLOBAL] if words[:1] == ["famcli"] else words
    path: tuple[str, ...] = ()
    while words and path + (words[0],) in TREE:
        path, words = path + (words[0],), words[1:]
    rest = " ".join(words)
    inner = None
    if path == ("sweep",) and " -- " in f" {rest} ":
        rest, inner = (f" {rest} ".split(" -- ", 1) + [""])[:2]
    listed = set(OPTION.findall(help_texts[path])) if path in help_texts else set()
    named = {o.split("=", 1)[0] for o in OPTION.findall(rest)}
    unknown = sorted(named - listed) + inner_unknown
    if inner is not None:
        inner_path, inner_unknown = _unknown_options(inner.strip(), help_texts)
        unknown += [f"{' '.join(inner_path)} {o}" for o in inner_unknown]
    return path, unknown


def test_example_lines_found():
    pages = {e[0] for e in EXAMPLES}
    assert {"validation.md", "recording-your-arena.md", "sweep.md", "homing.md"} <= pages
    # a continuation is joined, the leading prompt dropped
    assert any(t.startswith("famcli sweep -o sweep-raw") and "-- analyze rotation arena" in t for _, _, t in EXAMPLES)


def test_example_options_exist(help_texts):
    problems = []
    for page, line, text in EXAMPLES:
        path, unknown = _unknown_options(text, help_texts)
        if not path or isinstance(TREE[path], click.Group):
            problems.append(f"{page}:{line}: no famcli command in: {text}")
        elif unknown:
            problems.append(f"{page}:{line}: `famcli {' '.join(path)}` has no option {unknown}: {text}")
    assert not problems, "\n".join(problems)


def test_unknown_option_is_caught(help_texts):
    assert _unknown_options("famcli -q extract video v.mp4 -o a --every 2 --fsp 3", help_texts) == \
        (("extract", "video"), ["--fsp"])
    assert _unknown_options("famcli sweep -o s --param raw-size=16x12 -- analyze rotation a --raw-sise 1x1",
                            help_texts) == (("sweep",), ["analyze rotation --raw-sise"])
    assert _unknown_options("famcli score $(famcli -q datasets fetch --al x) d -o s.csv", help_texts) == \
        (("score",), ["datasets fetch --al"])
    # a pipeline's other programs have their own options; famcli's still count
    assert _unknown_options("famcli score m d -o - --jsn | sort -t, -k6 -g", help_texts) == (("score",), ["--jsn"])


def test_every_page_is_reachable_from_the_readme():
    readme = (ROOT / "README.md").read_text()
    assert "docs/index.md" in readme
    linked = set()
    for page in ("index.md", "commands.md"):
        linked |= set(re.findall(r"\]\(([\w.-]+\.md)(?:#[^)]*)?\)", (DOCS / page).read_text()))
    orphans = sorted(p.name for p in DOCS.glob("*.md") if p.name not in linked | {"index.md"})
    assert not orphans, f"pages linked neither from docs/index.md nor docs/commands.md: {orphans}"


# --- the team's data folder is named only where developers read ------------------------------------

# The one user-facing page allowed to name it: docs/developing.md (how the tests find real data).
_TEAM_DATA = re.compile(r"\.\./shared\b|\bshared/(?:datasets|reference)\b")


def _string_constants(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every string literal in a Python file: docstrings, messages, f-string parts."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            out.append((node.lineno, node.value))
    return out


def team_data_mentions() -> list[str]:
    found = []
    for page in sorted(DOCS.rglob("*.md")) + [ROOT / "README.md"]:
        if page == DOCS / "developing.md":
            continue
        for number, line in enumerate(page.read_text().splitlines(), 1):
            if _TEAM_DATA.search(line):
                found.append(f"{page.relative_to(ROOT)}:{number}: {line.strip()}")
    for path in sorted((ROOT / "famcli").rglob("*.py")):
        for number, text in _string_constants(path):
            if _TEAM_DATA.search(text):
                found.append(f"{path.relative_to(ROOT)}:{number}: {text.strip()[:120]}")
    return found


# docs/troubleshooting.md is being rewritten by its owner; until then its two known mentions (and no
# others) are tolerated. Delete this once that page names no ../shared.
def test_no_user_facing_text_names_the_team_data_folder():
    found = team_data_mentions()
    assert not found, "../shared is named outside docs/developing.md:\n" + "\n".join(found)
    assert _TEAM_DATA.search((DOCS / "developing.md").read_text())  # the page that explains it does


def test_team_data_pattern():
    for text in ("see ../shared/datasets", "`../shared`", "shared/reference/thesis.txt", "x/shared/datasets/y"):
        assert _TEAM_DATA.search(text), text
    for text in ("2 shared cores", "/shared/arena", "options shared between commands", "../sharedx"):
        assert not _TEAM_DATA.search(text), text


# --- the generated parts of the guide (docs/tools/generated.py) -----------------------------------

def _generator():
    import importlib.util

    spec = importlib.util.spec_from_file_location("docs_generated", DOCS / "tools" / "generated.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _reproduce_steps() -> list[str]:
    """The step names famcli/reproduce.py times: the string given to every ``step(…)`` call."""
    tree = ast.parse((ROOT / "famcli" / "reproduce.py").read_text())
    calls = [node for node in ast.walk(tree) if isinstance(node, ast.Call)
             and "step" in (getattr(node.func, "id", ""), getattr(node.func, "attr", ""))  # step(…) or run.step(…)
             and node.args and isinstance(node.args[0], ast.Constant)]
    return [node.args[0].value for node in sorted(calls, key=lambda n: n.lineno)]


def test_generated_parts_are_in_the_generated_format():
    gen = _generator()
    parts = {}
    for page in ("getting-started.md", "index.md"):
        for m in gen.MARKED.finditer((DOCS / page).read_text()):
            parts[m.group("name")] = m.group("body")
            assert gen.canonical(m.group("name"), m.group("body")) == m.group("body"), \
                f"{page}: the generated part {m.group('name')} was edited by hand; run make docs-timings"
    assert set(parts) == set(gen.RENDERERS)
    timings, cpus, _, total = gen.parse_timings(parts["reproduce-timings"])
    steps = _reproduce_steps()
    assert len(steps) >= 10
    # every step the run times is listed, and nothing else; the real-imagery steps only with DATA
    stale = "docs/getting-started.md's timings are not those of famcli/reproduce.py's steps; run make docs-timings"
    assert set(timings) <= set(steps), (stale, sorted(set(timings) - set(steps)))
    assert {s for s in steps if not s.startswith(gen.DATA_PREFIX)} <= set(timings), stale
    assert list(timings) == [s for s in steps if s in timings], stale  # in the order the run takes them
    assert total == pytest.approx(sum(timings.values()), abs=0.05 * len(timings) + 0.5)
    assert parts["reproduce-total"] == gen.render_total({"all": total}, cpus)
    labels = [folder for folders, _ in gen.parse_tree(parts["results-tree"]) for folder in folders]
    for folder in ("rotation/", "translation/", "work/", "homing/photo-room-straight/"):
        assert folder in labels


def test_generator_on_a_hand_made_results_folder(tmp_path):
    gen = _generator()
    results = tmp_path / "results"
    for rel in ("REPORT.md", "checks.json", ".famcli-results", "rotation/table.md", "rotation/run.json",
                "sports-hall/rotation/table.md", "sports-hall/rotation/run.json", "translation/map.csv",
                "work/arena/frames.csv", "work/textons.npz"):
        (results / rel).parent.mkdir(parents=True, exist_ok=True)
        (results / rel).write_text("x")
    (results / "checks.json").write_text(json.dumps({"problems": [], "timings_s": {"render": 2.04, "train textons": 123.4}}))
    tree = gen.render_tree(gen.tree_of(results))
    assert tree == ("\n```\nresults/\n    REPORT.md  checks.json\n  rotation/  sports-hall/rotation/\n"
                    "      run.json  table.md\n  translation/\n      map.csv\n  work/\n      arena/  textons.npz\n```\n")
    assert gen.canonical("results-tree", tree) == tree
    table = gen.render_timings({"render": 2.04, "train textons": 123.4}, 2, "2026-01-02")
    assert table == ("\n`make reproduce` on 2026-01-02, 2 cores:\n\n| step | wall time |\n|---|---:|\n"
                     "| render | 2.0 s |\n| train textons | 123 s |\n| **total** | **125 s** |\n\n")
    assert gen.parse_timings(table) == ({"render": 2.0, "train textons": 123.0}, 2, "2026-01-02", 125.0)
    page = "a <!-- begin generated: reproduce-total -->old<!-- end generated: reproduce-total --> b"
    assert gen.refresh(page, results) == \
        f"a <!-- begin generated: reproduce-total -->125 s of steps on a {os.cpu_count()}-core machine" \
        "<!-- end generated: reproduce-total --> b"
    with pytest.raises(ValueError):
        gen.canonical("reproduce-timings", "| render | 2.0 s |")


def test_runner_expands_famcli_substitutions_and_variables(tmp_path):
    env = {"A": "one two", "PATH": os.environ["PATH"]}
    assert _expand("famcli x $A ${A}", tmp_path, env) == "famcli x one two one two"
    assert _expand("famcli x $(famcli --version) y", tmp_path, env).startswith("famcli x famcli, version ")
    assert _expand("famcli x $(dirname $A)", tmp_path, env) is None  # another program: bash
    assert _expand('famcli x "$A"', tmp_path, env) is None  # quotes: bash
    assert _run("printf %s $A", tmp_path, env) == (0, "one two", "")


def test_runner_runs_a_continued_famcli_line_in_process_as_bash_reads_it(tmp_path, monkeypatch):
    env = {**os.environ, "FAMCLI_QUIET": "1", "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    line = "famcli datasets \\\n    list --json"
    by_bash = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert by_bash.returncode == 0 and json.loads(by_bash.stdout), by_bash.stderr

    def no_shell(*args, **kwargs):
        raise AssertionError(f"ran a process: {args}")

    monkeypatch.setattr(subprocess, "run", no_shell)
    assert _run(line, tmp_path, env) == (0, by_bash.stdout, "")
    quoted = "famcli datasets \\\n    list --json 'x'"  # in quotes a backslash-newline may be text: bash decides
    with pytest.raises(AssertionError, match="ran a process"):
        _run(quoted, tmp_path, env)
