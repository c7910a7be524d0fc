"""Shared fixtures: the real datasets in ../shared/datasets and an in-process CLI runner."""

from __future__ import annotations

import os
from pathlib import Path

import click
import pytest
from click.testing import CliRunner, Result

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATASETS = Path(os.environ.get("FAMCLI_SHARED_DATASETS", ROOT.parent / "shared" / "datasets"))


def _shared(name: str) -> Path:
    path = SHARED_DATASETS / name
    if not path.exists():
        reason = f"real test data not found: {path} (the team's ../shared/datasets is absent)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(reason + " — CI must have it")
        pytest.skip(reason)
    return path


@pytest.fixture(scope="session")
def shared_datasets() -> Path:
    """The folder of real datasets; skips (fails under CI=true) when absent."""
    return _shared("")


@pytest.fixture(scope="session")
def shared():
    """``shared("polyhaven-hdri/lebombo_1k.hdr")`` → path, skipping (failing under CI) when absent."""
    return _shared


class _FamcliEntry(click.Command):
    """famcli's real entry point, ``famcli.cli.main.main`` (its error handling and exit statuses included),
    as the command click's CliRunner invokes: CliRunner gives it captured stdin/stdout/stderr, the exit
    status from SystemExit and a separate ``stderr``."""

    def main(self, args=None, prog_name=None, **extra):
        from famcli.cli.main import main

        main([str(a) for a in (args or ())])


_ENTRY = _FamcliEntry("famcli")


def run_cli(*args: str, input: str | bytes | None = None) -> Result:
    """Run ``famcli ARGS`` in-process through the real entry point (error handling included)."""
    from famcli.infra.progress import set_quiet

    try:
        # catch_exceptions=False: main() turns every error into an exit status; anything else is a bug in a test
        return CliRunner().invoke(_ENTRY, [str(a) for a in args], input=input, catch_exceptions=False)
    finally:
        set_quiet(False)


@pytest.fixture
def cli():
    return run_cli


def assert_user_error(result: Result, *fragments: str) -> None:
    """The error contract for a user's mistake: exit status 1 (2 for a command-line mistake, which prints the
    command's usage line first), last stderr line 'Error: …' holding every fragment, no traceback, and not
    famcli's own "internal error" (exit 3).

    At least one fragment is required: an error test must say which error it expects.
    """
    assert fragments, "assert_user_error needs the words the error line must contain"
    lines = [l for l in result.stderr.strip().splitlines() if l.strip()]
    assert lines and lines[-1].startswith("Error: "), result.stderr
    assert "internal error" not in lines[-1], lines[-1]
    assert "Traceback" not in result.stderr, result.stderr
    usage = any(l.startswith("Usage: ") for l in lines)
    assert result.exit_code == (2 if usage else 1), (result.exit_code, lines[-1])
    for frag in fragments:
        assert frag in lines[-1], (frag, lines[-1])


# -- `make mutants` (FAMCLI_MUTANTS set; docs/testing.md) ------------------------------------------
# mutmut runs, for every mutant, each selected test that reached the mutated function, with -x. Two
# things make that fast: whole-pipeline tests (marked `slow`) are left out — the unit, reference and
# property tests guard the same functions in a fraction of the time — and the tests run fastest
# first (by the durations mutmut recorded in its stats run), so a killed mutant dies at its cheapest
# failing test instead of after an end-to-end run.
MUTANTS = bool(os.environ.get("FAMCLI_MUTANTS"))
if MUTANTS:
    # mutmut forks every mutant's run from one process. tqdm's default write lock is a multiprocessing
    # semaphore shared by all those forks: a mutant killed (or forked) while holding it leaves every
    # later bar waiting forever, a false "timeout" counted as killed. Each process gets a lock of its
    # own, and no monitor thread that could hold it at a fork.
    import threading

    import tqdm

    tqdm.tqdm.set_lock(threading.RLock())
    tqdm.tqdm.monitor_interval = 0
    # joblib's loky workers, started from a forked mutant whose parent already ran a loky pool, wait
    # forever (seen: every `run_trials` mutant a false timeout). Threads run the same parallel code
    # paths and give the same results, which is what the tests compare.
    import joblib

    joblib.parallel_config(backend="threading").__enter__()


# -- `make test-fast` (--fast; docs/developing.md) ----------------------------------------------------
# The fast loop leaves out the whole-pipeline tests (`-m "not slow"`) and the tests listed in
# tests/heavy-tests.txt: those that took 0.4 s or more in a measured run, and those of 0.75 s or more in a second
# one (two fault tests kept, so the loop still sends a signal and writes an output over an input). Every test
# file keeps tests in it.
HEAVY_TESTS = Path(__file__).with_name("heavy-tests.txt")


def pytest_addoption(parser):
    parser.addoption("--fast", action="store_true",
                     help="leave out the tests listed in tests/heavy-tests.txt (make test-fast)")


def _deselect_heavy(config, items):
    heavy = {line.strip() for line in HEAVY_TESTS.read_text().splitlines() if line.strip()}
    dropped = [item for item in items if item.nodeid in heavy]
    if dropped:
        config.hook.pytest_deselected(items=dropped)
        items[:] = [item for item in items if item.nodeid not in heavy]


# `make test` runs the files on two workers (pytest-xdist, --dist loadfile: a file's module fixtures are made
# once). With --no-loadscope-reorder (the Makefile's: xdist otherwise hands out the files with the most tests
# first, which left one worker 29 s behind the other) files are handed out in collection order, so the longest
# start first and the short ones fill in behind them (measured in docs/testing.md). A file not listed keeps its
# place after these; the order changes nothing else.
LONGEST_FILES_FIRST = (  # longest first, as measured on 2026-12-25
    "tests/faults/test_hardening_followups.py", "tests/test_docs.py", "tests/test_export_builds.py",
    "tests/test_reproduce.py", "tests/faults/test_faults.py", "tests/test_export_c.py", "tests/test_analyze_cli.py",
    "tests/test_render.py", "tests/test_sweep.py", "tests/faults/test_hardening_headers.py", "tests/test_package.py",
    "tests/test_simulate_cli.py", "tests/test_panorama.py", "tests/test_bad_input_files.py",
    "tests/test_route_blocks.py", "tests/test_analyze_route_cli.py", "tests/test_properties.py")


def _longest_first(items) -> None:
    rank = {name: i for i, name in enumerate(LONGEST_FILES_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))  # stable within a file


#: Every collected test (before -k, -m and --fast leave any out) → whether it is marked slow: the fast loop's
#: own test (tests/test_package.py) reads it. conftest's hook runs before pytest's deselection.
COLLECTED: dict[str, bool] = {}


def pytest_collection_modifyitems(config, items):
    COLLECTED.update({item.nodeid: item.get_closest_marker("slow") is not None for item in items})
    if config.getoption("--fast"):
        _deselect_heavy(config, items)
    if not MUTANTS:
        _longest_first(items)
        return
    kept = [item for item in items if item.get_closest_marker("slow") is None]
    if len(kept) < len(items):
        config.hook.pytest_deselected(items=[item for item in items if item.get_closest_marker("slow")])
    seconds = _recorded_seconds()
    kept.sort(key=lambda item: seconds.get(item.nodeid, 0.0))  # stable: file order among ties
    items[:] = kept


_SECONDS: dict[str, float] = {}


def _recorded_seconds() -> dict[str, float]:
    """Each test's duration in mutmut's stats run, read once (the forked mutant runs inherit it)."""
    stats = Path("mutmut-stats.json")  # mutmut runs the tests inside its mutants/ folder
    if not _SECONDS and stats.exists():
        import json

        _SECONDS.update(json.loads(stats.read_text())["duration_by_test"])
    return _SECONDS
