"""famcli in a terminal and a script (issue 16, items 1–6): help, exit statuses, progress, streams, doctor."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys

import click
import pytest

from famcli.cli.main import EXIT_INTERNAL, EXIT_USAGE, EXIT_USER, cli as famcli_group, main

from conftest import assert_user_error, run_cli


def famcli_process(*args, env=None, **kwargs) -> subprocess.CompletedProcess:
    """``famcli ARGS`` as a separate process (stderr not a terminal, as in a log or a pipe)."""
    return subprocess.run([sys.executable, "-m", "famcli", *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=120, **kwargs)


# -- 1. a bare group shows its help ---------------------------------------------------------------------------

def _groups(group: click.Group, path=()):
    ctx = click.Context(group)
    for name in group.list_commands(ctx):
        sub = group.get_command(ctx, name)
        if isinstance(sub, click.Group):
            yield (*path, name)
            yield from _groups(sub, (*path, name))


GROUPS = [(), *_groups(famcli_group)]


@pytest.mark.parametrize("path", GROUPS, ids=lambda p: " ".join(p) or "famcli")
def test_a_bare_group_prints_its_help_and_exits_0(path):
    r = run_cli(*path)
    assert r.exit_code == 0, r
    assert "Error" not in r.stderr and r.stderr == ""
    assert r.stdout == run_cli(*path, "--help").stdout  # exactly what --help prints
    assert r.stdout.startswith(f"Usage: famcli {' '.join(path)}".rstrip() + " [OPTIONS] COMMAND")


def test_every_group_is_covered():
    # the groups this test knows from the source: a new group must show up in GROUPS by itself
    assert {("datasets",), ("extract",), ("analyze",), ("simulate",)} <= set(GROUPS)


def test_bare_famcli_as_a_process():
    p = famcli_process()
    assert p.returncode == 0 and p.stderr == "" and "Commands:" in p.stdout


# -- 2. exit statuses: usage 2, user 1, internal 3 ----------------------------------------------------------

def test_exit_status_of_a_usage_error_is_2():
    r = run_cli("analyze", "rotation", "--no-such-option")
    assert r.exit_code == EXIT_USAGE == 2
    assert r.stderr.splitlines() == ["Usage: famcli analyze rotation [OPTIONS] DATASET",
                                     "Error: No such option '--no-such-option'."]


def test_exit_status_of_a_user_error_is_1(tmp_path):
    r = run_cli("datasets", "info", tmp_path / "missing")
    assert r.exit_code == EXIT_USER == 1
    assert r.stderr.splitlines()[-1].startswith("Error: ") and "Usage:" not in r.stderr


def test_a_usage_error_raised_by_a_command_prints_its_usage_and_exits_2():
    r = run_cli("datasets", "fetch")
    assert r.exit_code == 2
    assert r.stderr.splitlines() == ["Usage: famcli datasets fetch [OPTIONS] NAME...",
                                     "Error: name at least one dataset, or use --all"]


@click.command()
@click.option("--debug", is_flag=True)
def _buggy(debug):
    {}["key"]  # famcli's own bug: a KeyError nobody handles


def _run(command, *args):
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(args), command=command)
        except SystemExit as exc:
            return exc.code, err.getvalue()
    return 0, err.getvalue()


def test_an_internal_error_exits_3_and_says_where_to_report_it():
    code, err = _run(_buggy)
    assert code == EXIT_INTERNAL == 3
    lines = err.splitlines()
    assert len(lines) == 2, err
    assert lines[0].startswith("Error: internal error KeyError: 'key' (at test_terminal.py:")
    assert lines[0].endswith("run with --debug for the traceback)")
    assert lines[1].startswith("This is a bug in famcli ") and "Please report it to " in lines[1]
    assert "--debug" in lines[1] and "Traceback" not in err


def test_an_internal_error_with_debug_raises_the_original_exception():
    with pytest.raises(KeyError):
        main(["--debug"], command=_buggy)


def test_exit_statuses_are_distinct_from_each_other_and_from_signals():
    assert len({EXIT_USER, EXIT_USAGE, EXIT_INTERNAL, 130, 143}) == 5


# -- 3. progress: no bars off a terminal, -q anywhere, -v and logging, the environment ---------------------

class _Terminal(io.StringIO):
    def isatty(self):
        return True


def _stage_run(monkeypatch, stream):
    """progress() over 3 items with stderr = ``stream``; returns what reached it."""
    from famcli.infra import progress as p

    monkeypatch.setattr(sys, "stderr", stream)
    p.set_quiet(False)
    for _ in p.progress(range(3), desc="places", unit="place"):
        pass
    return stream.getvalue()


def test_no_bar_off_a_terminal_but_one_line_per_stage(monkeypatch):
    err = _stage_run(monkeypatch, io.StringIO())
    assert "\r" not in err
    lines = err.splitlines()
    assert len(lines) == 1 and re.fullmatch(r"places: 3 places in \d+\.\d s", lines[0]), err


def test_a_bar_on_a_terminal_redraws_and_leaves_no_stage_line(monkeypatch):
    err = _stage_run(monkeypatch, _Terminal())
    assert "\r" in err and "0/3" in err and "places in" not in err


def test_a_stage_stopped_by_an_error_writes_no_stage_line(monkeypatch):
    from famcli.infra import progress as p

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    p.set_quiet(False)
    bar = p.progress(total=5, desc="views", unit="view")
    with pytest.raises(ValueError):
        try:
            bar.update(2)
            raise ValueError("bad input")
        finally:
            bar.close()
    assert sys.stderr.getvalue() == ""


def test_a_stage_with_a_total_says_how_far_it_got(monkeypatch):
    from famcli.infra import progress as p

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    p.set_quiet(False)
    with p.progress(total=10, desc="frames", unit="frame") as bar:
        bar.update(4)
    assert re.fullmatch(r"frames: 4/10 frames in \d+\.\d s\n", sys.stderr.getvalue())


def test_a_long_stage_off_a_terminal_writes_a_line_every_interval(monkeypatch):
    """A clock that moves 4 s per item: with a line every 10 s, the lines come at 12, 24 and 36 s, when 3, 6 and 9
    items are done, each with the time left at the rate so far (also where stderr is not a terminal)."""
    from famcli.infra import progress as p

    clock = iter(range(0, 1000, 4))
    monkeypatch.setattr(p.time, "monotonic", lambda: float(next(clock)))
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    p.set_quiet(False)
    for _ in p.progress(range(10), desc="places", unit="place"):
        pass
    lines = sys.stderr.getvalue().splitlines()
    assert "\r" not in sys.stderr.getvalue()
    # 4 s an item: after 3 items (12 s) the 7 left take 28 s
    assert lines[:-1] == ["places: 3/10 places after 12 s, about 28 s left",
                          "places: 6/10 places after 24 s, about 16 s left",
                          "places: 9/10 places after 36 s, about 4 s left"]
    assert re.fullmatch(r"places: 10 places in \d+\.\d s", lines[-1])


@pytest.fixture(scope="module")
def coarse_turns(tmp_path_factory):
    from test_rotation_step import _turns

    h = list(range(0, 360, 30))
    return _turns(tmp_path_factory.mktemp("turns") / "turns", {"p0": h, "p1": h})


def _rotation(ds, out, *extra):
    return run_cli(*extra[:1], "analyze", "rotation", ds, "-o", out, "--representations", "raw", "--raw-size", "32x18",
                   "--smoothing-spans", "0", *extra[1:])


def _memory(ds, out, *extra):
    """build-memory of the turns; ``extra[0]`` (None: nothing) goes before the command, the rest after it."""
    return run_cli(*[e for e in extra[:1] if e], "build-memory", ds, "-o", out, "--representation", "raw", "--raw-size", "32x18",
                   *extra[1:])


def test_quiet_after_the_subcommand_is_the_same_as_before_it(coarse_turns, tmp_path):
    loud = _memory(coarse_turns, tmp_path / "a.npz", None)
    assert loud.exit_code == 0
    assert re.fullmatch(r"encoding \(raw 32x18\): 24 frames in \d+\.\d s", loud.stderr.splitlines()[0]), loud.stderr
    for where, args in (("before", ("-q",)), ("after", (None, "-q")), ("long", (None, "--quiet"))):
        r = _memory(coarse_turns, tmp_path / f"{where}.npz", *args)
        assert r.exit_code == 0 and r.stderr == "", (where, r.stderr)
        assert r.stdout == loud.stdout.replace(str(tmp_path / "a.npz"), str(tmp_path / f"{where}.npz"))


def test_famcli_quiet_in_the_environment(coarse_turns, tmp_path, monkeypatch):
    monkeypatch.setenv("FAMCLI_QUIET", "1")
    r = _memory(coarse_turns, tmp_path / "q.npz", None)
    assert r.exit_code == 0 and r.stderr == ""
    monkeypatch.setenv("FAMCLI_QUIET", "0")
    assert "encoding (raw 32x18): 24 frames" in _memory(coarse_turns, tmp_path / "l.npz", None).stderr


def test_simulate_homing_takes_quiet_after_the_subcommand():
    # the example: "No such option: -q" before; --help parses every option, -q among them
    r = run_cli("simulate", "homing", "-q", "--help")
    assert r.exit_code == 0 and "-q, --quiet" in r.stdout and "-v, --verbose" in r.stdout


def test_verbose_shows_debug_lines(coarse_turns, tmp_path):
    r = _memory(coarse_turns, tmp_path / "v.npz", None, "-v")
    assert r.exit_code == 0
    lines = r.stderr.splitlines()
    assert lines[0] == f"debug: read dataset {coarse_turns}: 24 frames"
    assert lines[-2].startswith(f"debug: wrote {tmp_path / 'v.npz'} (renamed into place from .v.npz.tmp-")
    assert lines[-1].startswith("stored 24 frames of turns")  # the note after it
    assert "debug:" not in _memory(coarse_turns, tmp_path / "p.npz", None).stderr


def test_messages_go_through_the_famcli_logger(monkeypatch):
    import logging

    from famcli.infra import progress as p

    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append((record.levelno, record.getMessage()))

    handler = Keep()
    p.logger.addHandler(handler)
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    try:
        p.set_quiet(False)
        p.info("note: a note")
        p.warn("a warning")
        p.debug("a detail")  # below the logger's level (INFO) unless -v
        p.set_verbosity(1)
        p.debug("another detail")
        p.set_quiet(True)
        p.info("note: silenced")
        p.warn("still said")
    finally:
        p.logger.removeHandler(handler)
        p.set_verbosity(0)
        p.set_quiet(False)
    assert records == [(logging.INFO, "note: a note"), (logging.WARNING, "a warning"),
                       (logging.DEBUG, "another detail"), (logging.WARNING, "still said")]
    assert sys.stderr.getvalue().splitlines() == ["note: a note", "Warning: a warning", "debug: another detail",
                                                  "Warning: still said"]


def test_use_logging_hands_the_messages_to_the_application(monkeypatch, caplog):
    import logging

    from famcli.infra import progress as p

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    p.use_logging()
    try:
        with caplog.at_level(logging.INFO, logger="famcli"):
            p.warn("for the application")
    finally:
        p.logger.propagate = False
        p.logger.addHandler(p._handler)
    assert {(r.name, r.levelno, r.getMessage()) for r in caplog.records} == {("famcli", logging.WARNING, "for the application")}
    assert sys.stderr.getvalue() == ""


def test_environment_variables_are_shown_in_help():
    def help_of(*path):
        return " ".join(run_cli(*path, "--help").stdout.split())  # unwrapped

    assert "[env var: FAMCLI_QUIET]" in help_of()
    assert "[env var: FAMCLI_DASK_TIMEOUT; default: 10s]" in help_of("sweep")
    assert "[env var: FAMCLI_CACHE]" in help_of("datasets", "fetch")


def test_dask_timeout_reaches_the_client(monkeypatch, tmp_path):
    import distributed

    import famcli.sweep as sweep_module

    seen = []

    def client(address, timeout):
        seen.append((address, timeout))
        raise OSError("refused")

    monkeypatch.setattr(distributed, "Client", client)
    for env, option, want in ((None, [], "10s"), ("3s", [], "3s"), ("3s", ["--dask-timeout", "2m"], "2m")):
        if env:
            monkeypatch.setenv("FAMCLI_DASK_TIMEOUT", env)
        r = run_cli("sweep", "-o", tmp_path / "s", "--scheduler", "tcp://127.0.0.1:9", *option, "--",
                    "analyze", "rotation", "ds")
        assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9: refused" in r.stderr
        assert seen[-1] == ("tcp://127.0.0.1:9", want)
    assert sweep_module.DASK_TIMEOUT == "10s"


# -- 4. outputs and streams: never rename over a link or a device; -o -; --json ------------------------------

@pytest.fixture(scope="module")
def scored(coarse_turns, tmp_path_factory):
    """A raw perfect memory of the turns, and the CSV famcli score writes to a file."""
    folder = tmp_path_factory.mktemp("scored")
    memory = folder / "m.npz"
    assert run_cli("-q", "build-memory", coarse_turns, "-o", memory, "--representation", "raw",
                   "--raw-size", "32x18").exit_code == 0
    csv = folder / "scores.csv"
    r = run_cli("-q", "score", memory, coarse_turns, "-o", csv)
    assert r.exit_code == 0, r.stderr
    return memory, csv


def test_score_to_stdout_is_the_csv_it_writes_to_a_file(coarse_turns, scored, tmp_path, monkeypatch):
    memory, csv = scored
    monkeypatch.chdir(tmp_path)
    r = run_cli("-q", "score", memory, coarse_turns, "-o", "-")
    assert r.exit_code == 0, r.stderr
    assert r.stdout == csv.read_text()
    assert list(tmp_path.iterdir()) == []  # no file named "-", no temporary left


def test_score_json_is_the_csv_as_records(coarse_turns, scored, tmp_path):
    import json

    import pandas as pd

    memory, csv = scored
    r = run_cli("-q", "score", memory, coarse_turns, "-o", "-", "--json")
    assert r.exit_code == 0, r.stderr
    records = json.loads(r.stdout)
    table = pd.read_csv(csv, keep_default_na=False)
    assert len(records) == len(table) == 24 and list(records[0]) == list(table.columns)
    for record, (_, row) in zip(records, table.iterrows()):
        for column in table.columns:
            want, got = row[column], record[column]
            if isinstance(want, str):
                assert got == (want or None), column
            else:
                assert got == pytest.approx(float(want), rel=1e-9), column
    # and the same JSON in a file
    r = run_cli("-q", "score", memory, coarse_turns, "-o", tmp_path / "s.json", "--json")
    assert r.exit_code == 0 and json.loads((tmp_path / "s.json").read_text()) == records


def test_overwrite_never_replaces_a_symbolic_link(coarse_turns, scored, tmp_path):
    memory, _ = scored
    real = tmp_path / "real.csv"
    real.write_text("mine\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    r = run_cli("score", memory, coarse_turns, "-o", link, "--overwrite")
    assert_user_error(r, f"{link} is a symbolic link (to {real})", "never links")
    assert link.is_symlink() and real.read_text() == "mine\n"
    assert_user_error(run_cli("score", memory, coarse_turns, "-o", link), f"{link} already exists")
    # a dangling link too
    dangling = tmp_path / "dangling.csv"
    dangling.symlink_to(tmp_path / "nowhere.csv")
    assert_user_error(run_cli("score", memory, coarse_turns, "-o", dangling, "--overwrite"), "is a symbolic link")
    assert dangling.is_symlink() and not (tmp_path / "nowhere.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling.csv", "link.csv", "real.csv"]


def test_a_folder_output_never_replaces_a_symbolic_link(coarse_turns, tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (real / "keep.txt").write_text("mine")
    (tmp_path / "link").symlink_to(real)
    r = _rotation(coarse_turns, tmp_path / "link", "-q", "--overwrite")
    assert_user_error(r, "is a symbolic link")
    assert (tmp_path / "link").is_symlink() and (real / "keep.txt").read_text() == "mine"


def test_atomic_file_refuses_a_link_that_appears_while_the_output_is_built(tmp_path):
    from famcli.infra.atomic import atomic_file
    from famcli.infra.errors import InputError

    (tmp_path / "real").write_text("mine")
    target = tmp_path / "out.csv"
    with pytest.raises(InputError, match="is a symbolic link"):
        with atomic_file(target, overwrite=True) as tmp:
            tmp.write_text("new")
            target.symlink_to(tmp_path / "real")  # a rival puts a link there meanwhile
    assert target.is_symlink() and (tmp_path / "real").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv", "real"]


def test_dev_stdout_and_dev_null_are_written_through_not_replaced(coarse_turns, scored):
    memory, csv = scored
    # a real process: fd 1 is a pipe, /dev/stdout a link to it
    p = famcli_process("-q", "score", memory, coarse_turns, "-o", "/dev/stdout", "--overwrite")
    assert p.returncode == 0, p.stderr
    assert p.stdout == csv.read_text()
    p = famcli_process("-q", "score", memory, coarse_turns, "-o", "/dev/null", "--overwrite")
    assert p.returncode == 0 and p.stdout == "" and p.stderr == ""
    assert os.path.islink("/dev/stdout") and os.path.exists("/dev/null") and not os.path.isfile("/dev/null")


def test_stdout_is_refused_where_the_output_is_a_folder(coarse_turns, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = _rotation(coarse_turns, "-")
    assert_user_error(r, "'-' (standard output) takes a single table; this command writes a folder")
    assert r.exit_code == 2 and list(tmp_path.iterdir()) == []
    r = run_cli("build-memory", coarse_turns, "-o", "-", "--representation", "raw")
    assert_user_error(r, "this command writes a file that is not a table")


def test_analyze_json_is_its_table_csv(coarse_turns, tmp_path):
    import json

    import pandas as pd

    r = _rotation(coarse_turns, tmp_path / "out", "-q", "--json")
    assert r.exit_code == 0, r.stderr
    records = json.loads(r.stdout)
    table = pd.read_csv(tmp_path / "out" / "table.csv")
    assert [rec["metric"] for rec in records] == list(table["metric"])
    assert [rec["raw"] for rec in records] == pytest.approx(list(table["raw"]), rel=1e-12)
    assert records[-1] == {"metric": "Places", "raw": 2}


def _text_columns(stdout: str) -> list[list[str]]:
    """The cells of a fixed-width text table, cut where its header's words start."""
    lines = [line for line in stdout.splitlines() if line.strip()]
    starts = [m.start() for m in re.finditer(r"\S+", lines[0])]
    return [[line[a:b].strip() for a, b in zip(starts, [*starts[1:], None])] for line in lines]


def test_datasets_list_json_is_the_table(tmp_path):
    import json

    text = run_cli("datasets", "list", "--cache", tmp_path).stdout
    records = json.loads(run_cli("datasets", "list", "--cache", tmp_path, "--json").stdout)
    rows = _text_columns(text.split("\ncache:")[0])[1:]
    assert len(records) == len(rows) > 10
    for record, row in zip(records, rows):
        assert [record["name"], record["kind"], record["licence"]] == row[:3]
        assert ("yes" if record["indoor"] else "no") == row[-2]
        assert row[-1] == ("built-in" if record["kind"] == "world" else "yes" if record["cached"] else "no")
        assert record["path"] is None  # an empty cache
    from famcli import catalog

    sizes = {e["name"]: int(e.get("size_bytes", 0) or 0) for e in catalog.entries()}
    assert {r["name"]: r["size_bytes"] for r in records} == sizes


def test_extract_bag_list_json_is_the_table(shared):
    import json

    bags = [shared("ctu-spot-bags/raw.bag"), shared("ctu-spot-bags/compressed.bag")]
    text = run_cli("extract", "bag", "--list", *bags).stdout
    records = json.loads(run_cli("extract", "bag", "--list", "--json", *bags).stdout)
    rows, bag = [], None
    for line in text.splitlines():
        if not line.startswith(" "):
            bag = line
        elif line.split()[0] != "topic":
            words = line.split()
            rows.append({"bag": bag, "topic": words[0], "type": words[1], "count": int(words[2]),
                         "kind": words[3] if len(words) > 3 else None})
    assert records == rows and len(rows) >= 2
    assert {"bag": str(bags[0]), "topic": "/spot/camera/hand_color/image", "type": "sensor_msgs/msg/Image",
            "count": 1, "kind": "image"} in records


def test_extract_bag_json_needs_list(tmp_path):
    r = run_cli("extract", "bag", tmp_path / "b.bag", "-o", tmp_path / "o", "--json")
    assert_user_error(r, "--json goes with --list")


# -- 5. help: every option explained, one default display; shell completion ---------------------------------

def _leaves(group=famcli_group, path=()):
    ctx = click.Context(group)
    for name in group.list_commands(ctx):
        sub = group.get_command(ctx, name)
        if isinstance(sub, click.Group):
            yield from _leaves(sub, (*path, name))
        else:
            yield (*path, name), sub


LEAVES = list(_leaves())


def test_every_option_of_every_command_has_help():
    missing = [f"famcli {' '.join(path)} {p.opts[-1]}" for path, cmd in LEAVES for p in cmd.params
               if isinstance(p, click.Option) and not p.hidden and not (p.help or "").strip()]
    assert len(LEAVES) > 20 and missing == []


def test_defaults_show_as_they_are_typed():
    # a size is WxH (64x36) everywhere, never a Python tuple (64, 36); a list is what the option takes
    from famcli.cli.options import RESIZE, SIZE

    shown = 0
    for path, cmd in LEAVES:
        ctx = click.Context(cmd, info_name=path[-1])
        for p in cmd.params:
            if not isinstance(p, click.Option) or p.hidden:
                continue
            record = p.get_help_record(ctx)
            default = re.search(r"default: ([^\]]*)\]", record[1]) if record else None
            if default is None:
                continue
            shown += 1
            text = default.group(1)
            # click shows a tuple default (64, 36) as "64, 36"; "min(20, 0.6 × …)" is prose
            assert not re.match(r"\(?-?\d+(\.\d+)?, -?\d", text), (path, p.opts, text)
            if p.type in (SIZE, RESIZE) and re.match(r"\d", text):
                assert re.match(r"\d+x\d+\b", text), (path, p.opts, text)
                assert p.type.convert(text.split(";")[0].split()[0], p, ctx)  # the shown default parses
    assert shown > 100


def _complete_process(words: str, shell: str = "bash") -> str:
    """What a ``famcli`` process answers a shell's completion request for ``words`` (the env var, as a shell asks)."""
    cword = len(words.split()) - (0 if words.endswith(" ") else 1)
    p = subprocess.run([sys.executable, "-c", "from famcli.cli.main import main; main()"], capture_output=True,
                       text=True, timeout=60, env={**os.environ, "_FAMCLI_COMPLETE": f"{shell}_complete",
                                                   "COMP_WORDS": words, "COMP_CWORD": str(cword)})
    assert p.returncode == 0 and p.stderr == "", p.stderr
    return p.stdout


def _complete(words: str) -> list[tuple[str, str]]:
    """The same answer in this process (click's ShellComplete, as the env var runs it), as (type, value)."""
    from click.shell_completion import ShellComplete

    args = words.split()[1:]
    incomplete = "" if words.endswith(" ") else args.pop()
    items = ShellComplete(famcli_group, {}, "famcli", "_FAMCLI_COMPLETE").get_completions(args, incomplete)
    return [(item.type, item.value) for item in items]


def test_completion_script_and_answers_of_a_process():
    p = subprocess.run([sys.executable, "-c", "from famcli.cli.main import main; main()"], capture_output=True,
                       text=True, timeout=60, env={**os.environ, "_FAMCLI_COMPLETE": "bash_source"})
    assert p.returncode == 0 and "_famcli_completion()" in p.stdout and "complete -o nosort -F" in p.stdout
    answer = _complete_process("famcli simulate homing ")
    assert answer.splitlines() == ["plain,photo-room", "plain,sports-hall", "plain,panorama-room:", "dir,"]
    assert answer.splitlines() == [f"{t},{v}" for t, v in _complete("famcli simulate homing ")]
    assert _complete_process("famcli datasets fetch le", "zsh").split("\n")[:3] == ["plain", "lebombo", "_"]


def test_completion_of_commands_worlds_representations_and_catalogue_names():
    from famcli import catalog
    from famcli.features.base import representation_names
    from famcli.worlds import WORLD_FORMS

    assert _complete("famcli ana") == [("plain", "analyze")]
    assert ("plain", "rotation") in _complete("famcli analyze ")
    # worlds: the built-in ones (those famcli.worlds documents), panorama-room:, or a dataset folder
    worlds = _complete("famcli datasets render ")
    assert worlds == [("plain", "photo-room"), ("plain", "sports-hall"), ("plain", "panorama-room:"), ("dir", "")]
    assert {w for _, w in worlds[:2]} <= set(WORLD_FORMS)
    panoramas = sorted(e["name"] for e in catalog.entries() if e["kind"] == "panorama" and e["name"].startswith("st"))
    assert _complete("famcli datasets render panorama-room:st") == [("plain", f"panorama-room:{n}") for n in panoramas]
    assert len(panoramas) == 2
    # representations: one name, or the next of a list (each once)
    assert _complete("famcli build-memory arena --representation ") == [("plain", n) for n in representation_names()]
    assert _complete("famcli analyze rotation arena --representations raw,") == [
        ("plain", f"raw,{n}") for n in representation_names() if n != "raw"]
    assert _complete("famcli analyze rotation arena --representations raw,te") == [("plain", "raw,textons")]
    # catalogue datasets and collections
    assert _complete("famcli datasets fetch le") == [("plain", "lebombo")]
    assert ("plain", "polyhaven-hdri") in _complete("famcli datasets fetch poly")


# -- 6. famcli doctor -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def doctor_json(tmp_path_factory, shared_datasets):
    """``famcli doctor --json`` in a process whose cache holds one catalogue dataset (lebombo)."""
    import json

    cache = tmp_path_factory.mktemp("cache")
    from famcli import catalog

    catalog.fetch("lebombo", cache_dir=cache, from_dir=shared_datasets)
    p = famcli_process("doctor", "--json", env={"FAMCLI_CACHE": str(cache), "FAMCLI_DATASETS_PATH": ""})
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout), cache


def test_doctor_reports_the_versions_importlib_metadata_has(doctor_json):
    import platform
    from importlib import metadata

    from packaging.requirements import Requirement

    import famcli

    report, _ = doctor_json
    assert report["famcli"]["version"] == metadata.version("famcli") == famcli.__version__
    assert report["python"]["version"] == platform.python_version()
    requirements = [Requirement(r) for r in metadata.requires("famcli")]
    required = [r.name for r in requirements if r.marker is None]
    assert list(report["dependencies"]) == required and len(required) > 10
    assert report["dependencies"] == {name: metadata.version(name) for name in required}
    optional = {r.name for r in requirements if r.marker is not None} - set(required)
    assert set(report["optional_dependencies"]) == optional


def test_doctor_reports_opencv_blas_cache_and_compiler(doctor_json):
    import shutil
    import tempfile

    import cv2
    import numpy as np
    from threadpoolctl import threadpool_info

    report, cache = doctor_json
    cv = report["opencv"]
    assert cv["version"] == cv2.__version__
    assert cv["ffmpeg"] == ("FFMPEG" in cv["video_backends"])
    # the check's verdict for MJPG in AVI, against a write and read-back here
    with tempfile.TemporaryDirectory() as tmp:
        path = f"{tmp}/x.avi"
        w = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (32, 24))
        for k in range(4):
            w.write(np.full((24, 32, 3), 40 * k, np.uint8))
        w.release()
        c, n = cv2.VideoCapture(path), 0
        while c.read()[0]:
            n += 1
    mjpg = next(c for c in cv["video_codecs"] if c["fourcc"] == "MJPG")
    assert mjpg["works"] == (n == 4) and mjpg["frames_read"] == n
    # BLAS: threadpoolctl's libraries (numpy's among them) with their threads; the thread count is the
    # doctor process's own (earlier tests, e.g. joblib's, may have limited this process's BLAS threads)
    numpy_here = {(b["filepath"], b["version"]) for b in threadpool_info()
                  if b["user_api"] == "blas" and "numpy" in b["filepath"]}
    reported = {(b["filepath"], b["version"]) for b in report["blas"]}
    assert numpy_here and numpy_here <= reported
    assert all(isinstance(b["num_threads"], int) and b["num_threads"] >= 1 for b in report["blas"])
    # the cache: the folder of FAMCLI_CACHE, holding exactly the dataset put there
    assert report["cache"]["folder"] == str(cache) and report["cache"]["from"] == "FAMCLI_CACHE"
    assert report["cache"]["cached"] == ["lebombo"] and report["cache"]["exists"]
    cc = report["c_compiler"]
    assert cc["found"] == any(shutil.which(n) for n in ("cc", "gcc", "clang"))
    if cc["found"]:
        assert cc["path"] == shutil.which(cc["command"])


def test_doctor_text_says_the_same(doctor_json, monkeypatch):
    report, cache = doctor_json
    monkeypatch.setenv("FAMCLI_CACHE", str(cache))
    monkeypatch.setenv("FAMCLI_DATASETS_PATH", "")
    r = run_cli("doctor")
    assert r.exit_code == 0 and r.stderr == ""  # FFmpeg's own lines are kept off stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith(f"famcli      {report['famcli']['version']}  (")
    for name, version in report["dependencies"].items():
        assert re.search(rf"^  {re.escape(name)} +{re.escape(version)}$", r.stdout, re.M), name
    assert f"opencv      {report['opencv']['version']}, FFmpeg " in r.stdout
    assert re.search(r"^  MJPG \.avi  works$", r.stdout, re.M)
    assert f"cache       {cache}  (FAMCLI_CACHE; exists" in r.stdout
    assert "  data      1 of " in r.stdout and "catalogue datasets cached: lebombo" in r.stdout
