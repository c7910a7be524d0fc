"""Faults in real famcli processes: signals, a full disk, a read-only or forbidden folder, rival writers, caps.

Each case runs the venv's ``famcli`` script on tiny generated inputs and checks
(harness.check_failure): the exit status, exactly one ``Error:`` line with the
expected words, no traceback, no temporary output left, inputs byte-identical.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from harness import (SIGNALS, check_failure, file_size_limit, hashes, run, signal_mid_run, start, temporaries,
                     wait_for, write_panorama)

# 1440 views of 320x180: several seconds of writing, so a signal lands mid-run
LONG_EXTRACT = ["--step", "0.25", "--size", "320x180"]
SHORT_EXTRACT = ["--step", "30", "--size", "32x18"]


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """pano.png, a 12-view dataset DS cut from it, and mem.npz built on DS."""
    from famcli.camera import Camera
    from famcli.sources.panorama import extract_panoramas

    root = tmp_path_factory.mktemp("faults")
    write_panorama(root / "pano.png")
    extract_panoramas([root / "pano.png"], root / "DS", camera=Camera(32, 18, 90.0), step_deg=30.0)
    result = run(["-q", "build-memory", "DS", "-o", "mem.npz", "--representation", "raw"], cwd=root)
    assert result.returncode == 0, result.stderr
    return root


@pytest.fixture
def case(work, tmp_path) -> Path:
    """A fresh folder holding copies of the inputs (so one case cannot disturb another's)."""
    shutil.copy(work / "pano.png", tmp_path)
    shutil.copy(work / "mem.npz", tmp_path)
    shutil.copytree(work / "DS", tmp_path / "DS")
    return tmp_path


def inputs(folder: Path) -> list[Path]:
    return [folder / "pano.png", folder / "mem.npz", folder / "DS"]


def older_output(folder: Path, name: str = "X") -> dict[str, str]:
    result = run(["-q", "extract", "panorama", "pano.png", "-o", name, *SHORT_EXTRACT], cwd=folder)
    assert result.returncode == 0, result.stderr
    return hashes(folder / name)


# -- signals ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("overwrite", [False, True], ids=["new", "overwrite"])
@pytest.mark.parametrize("name", list(SIGNALS))
def test_signal_mid_run_cleans_up(case, name, overwrite):
    signum, code = SIGNALS[name]
    old = older_output(case) if overwrite else None
    before = hashes(*inputs(case))
    result = signal_mid_run(["extract", "panorama", "pano.png", "-o", "X", *LONG_EXTRACT,
                             *(["--overwrite"] if overwrite else [])], case, "X", signum)
    check_failure(result, code, ["aborted"], case, before, inputs(case))
    if overwrite:
        assert hashes(case / "X") == old  # the older output is whole
    else:
        assert not (case / "X").exists()


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            if int(stat.read_text().rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(stat.parent.name))
    return found


def test_sigterm_stops_a_parallel_sweep_and_its_workers(case):
    from harness import wait_for

    before = hashes(*inputs(case))
    proc = start(["sweep", "-o", "S", "--param", "step=30,60,90,120", "--jobs", "2", "--",
                  "analyze", "rotation", "DS", "--representations", "raw"], case)
    # Two worker processes start (import famcli, numpy, OpenCV) before the first point: on a loaded
    # 2-core machine that alone has taken over 30 s, the harness's default wait.
    wait_for(lambda: any((p / "runs").is_dir() for p in case.glob(".S.tmp-*")) and len(_children(proc.pid)) >= 2, proc,
             timeout=120)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    check_failure(subprocess.CompletedProcess(proc.args, proc.returncode, out, err), 143, ["aborted"], case, before,
                  inputs(case))
    assert not (case / "S").exists()
    deadline = time.monotonic() + 20
    while any(Path(f"/proc/{w}").exists() for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [w for w in workers if Path(f"/proc/{w}/stat").exists()
                and Path(f"/proc/{w}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"], "workers outlived the sweep"


# A command whose pool thread fails while the main thread runs, as loky's manager thread did once in CI after
# the SIGTERM above (KeyError of a cancelled work item, printed after "Error: aborted"): with SIG set, the
# command signals itself first, so the thread fails during the abort.
_THREAD_FAILS = """
import os, signal, sys, threading, click
from famcli.cli.main import main

@click.command()
def cmd():
    fail = threading.Event()
    def pool():
        fail.wait()
        raise KeyError(1)
    thread = threading.Thread(target=pool, name="ExecutorManagerThread")
    thread.start()
    try:
        if os.environ.get("SIG"):
            os.kill(os.getpid(), signal.SIGTERM)
            threading.Event().wait(5)
    finally:
        fail.set()
        thread.join()

main([], command=cmd)
"""


@pytest.mark.parametrize("signalled", [True, False], ids=["after-sigterm", "no-signal"])
def test_a_pool_thread_failing_during_an_abort_prints_no_traceback(signalled):
    import sys

    env = {**os.environ, "SIG": "1" if signalled else ""}
    proc = subprocess.run([sys.executable, "-c", _THREAD_FAILS], capture_output=True, text=True, env=env, timeout=60)
    if signalled:
        assert (proc.returncode, proc.stderr) == (143, "Error: aborted\n")
    else:  # a thread that fails in a run no signal stopped is a bug: Python's report stays
        assert proc.returncode == 0 and "Traceback" in proc.stderr and "KeyError: 1" in proc.stderr


def test_killed_run_leaves_a_temporary_that_the_next_run_removes(case):
    before = hashes(*inputs(case))
    result = signal_mid_run(["extract", "panorama", "pano.png", "-o", "X", *LONG_EXTRACT], case, "X", signal.SIGKILL)
    assert result.returncode == -signal.SIGKILL
    left = temporaries(case)
    assert len(left) == 1 and left[0].startswith(".X.tmp-")  # SIGKILL cannot be handled
    past = time.time() - 60
    os.utime(case / left[0], (past, past))  # a minute later
    again = run(["extract", "panorama", "pano.png", "-o", "X", *SHORT_EXTRACT], cwd=case)
    assert again.returncode == 0, again.stderr
    notes = [l for l in again.stderr.splitlines() if "temporary output" in l]
    assert notes == [f"note: removed 1 temporary output left by an interrupted run: {case / left[0]}"]
    assert temporaries(case) == [] and len(list((case / "X" / "frames").iterdir())) == 12
    assert hashes(*inputs(case)) == before


def test_a_running_rivals_temporary_is_not_removed(case):
    proc = start(["-q", "extract", "panorama", "pano.png", "-o", "X", *LONG_EXTRACT], case)
    try:
        from harness import frames_in_temporary, wait_for

        wait_for(lambda: frames_in_temporary(case, "X") >= 5, proc)
        tmp = temporaries(case)[0]
        past = time.time() - 60
        os.utime(case / tmp, (past, past))  # old, but locked by its live owner
        other = run(["extract", "panorama", "pano.png", "-o", "X", *SHORT_EXTRACT, "--overwrite"], cwd=case)
        assert other.returncode == 0, other.stderr
        assert "temporary output" not in other.stderr and (case / tmp).is_dir()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=30)
    assert temporaries(case) == []


# -- a full disk (ulimit -f) -------------------------------------------------------------------------


@pytest.mark.parametrize("command,output", [
    (["build-memory", "DS", "-o", "m.npz", "--representation", "raw"], "m.npz"),
    (["extract", "panorama", "pano.png", "-o", "X", "--step", "10", "--size", "320x180"], "X"),
    (["analyze", "rotation", "DS", "-o", "R", "--representations", "raw", "--step", "30"], "R"),
], ids=["build-memory", "extract-panorama", "analyze-rotation"])
def test_file_size_limit(case, command, output):
    before = hashes(*inputs(case))
    result = run(command, cwd=case, preexec_fn=file_size_limit(20_000))
    check_failure(result, 1, [f"cannot write {output}", "file too large", "ulimit -f"], case, before, inputs(case))
    assert not (case / output).exists()


def test_file_size_limit_keeps_the_older_output(case):
    old = older_output(case)
    before = hashes(*inputs(case))
    result = run(["extract", "panorama", "pano.png", "-o", "X", "--step", "10", "--size", "320x180", "--overwrite"],
                 cwd=case, preexec_fn=file_size_limit(20_000))
    check_failure(result, 1, ["cannot write X", "file too large"], case, before, inputs(case))
    assert hashes(case / "X") == old


# -- read-only, full and forbidden folders -------------------------------------------------------------


@contextlib.contextmanager
def tmpfs(folder: Path, size: str):
    """A small tmpfs mounted at ``folder``; skips where the machine refuses mounts (not root, no CAP_SYS_ADMIN)."""
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                             capture_output=True, text=True) if shutil.which("mount") else None
    if mounted is None or mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.strip() if mounted else 'no mount command'}); "
                    "the file-size-limit cases cover the full disk")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def remount_read_only(folder: Path) -> None:
    subprocess.run(["mount", "-o", "remount,ro", str(folder)], check=True)


@pytest.mark.parametrize("command,output", [
    (["build-memory", "DS", "-o", "ro/m.npz", "--representation", "raw"], "m.npz"),
    (["extract", "panorama", "pano.png", "-o", "ro/X", *SHORT_EXTRACT], "X"),
], ids=["build-memory", "extract-panorama"])
def test_read_only_folder(case, command, output):
    with tmpfs(case / "ro", "1m") as ro:
        remount_read_only(ro)
        before = hashes(*inputs(case))
        result = run(command, cwd=case)
        check_failure(result, 1, [f"cannot write ro/{output}", "read-only file system"], ro, before, inputs(case))
        assert not (ro / output).exists()


def test_read_only_folder_keeps_the_older_output(case):
    with tmpfs(case / "ro", "1m") as ro:
        older_output(case, "ro/X")
        old = hashes(ro / "X")
        remount_read_only(ro)
        before = hashes(*inputs(case))
        result = run(["extract", "panorama", "pano.png", "-o", "ro/X", *SHORT_EXTRACT, "--overwrite"], cwd=case)
        check_failure(result, 1, ["cannot write ro/X", "read-only file system"], ro, before, inputs(case))
        assert hashes(ro / "X") == old


def test_full_disk(case):
    # 12 views of 64x36 as float32 (110 kB) do not fit on a 64 kB file system
    with tmpfs(case / "full", "64k") as full:
        before = hashes(*inputs(case))
        result = run(["build-memory", "DS", "-o", "full/m.npz", "--representation", "raw"], cwd=case)
        check_failure(result, 1, ["cannot write full/m.npz", "no space left on the device"], full, before, inputs(case))
        assert list(full.iterdir()) == []


def test_full_disk_estimated_before_work(case):
    with tmpfs(case / "full", "64k") as full:
        before = hashes(*inputs(case))
        result = run(["extract", "panorama", "pano.png", "-o", "full/X", "--step", "10", "--size", "160x90"], cwd=case)
        # 36 views of 160x90x3 bytes = 1.6 MB uncompressed
        check_failure(result, 1, ["36 views of 160x90 (uncompressed) would take up to 1.6 MB", "free"], full, before,
                      inputs(case))


def _without_root_file_permissions() -> None:
    """``preexec_fn``: root keeps its uid but loses CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH, so modes bind it."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for capability in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, capability, 0, 0, 0) != 0:  # PR_CAPBSET_DROP: gone from the exec'd process
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def test_permission_denied(case):
    """A folder the user may not write to (mode 0555). As root the run drops the capabilities that ignore modes."""
    (case / "locked").mkdir(mode=0o555)
    os.chmod(case / "locked", 0o555)
    before = hashes(*inputs(case))
    preexec = _without_root_file_permissions if os.geteuid() == 0 else None
    try:
        result = run(["build-memory", "DS", "-o", "locked/m.npz", "--representation", "raw"], cwd=case,
                     preexec_fn=preexec)
    except subprocess.SubprocessError as exc:
        pytest.skip(f"cannot drop root's file-permission capabilities here: {exc}")
    check_failure(result, 1, ["cannot write locked/m.npz", "permission denied"], case / "locked", before, inputs(case))
    assert list((case / "locked").iterdir()) == []


# -- two writers to one output -----------------------------------------------------------------------------


@pytest.mark.parametrize("command,output", [
    (["extract", "panorama", "pano.png", "-o", "C", "--step", "1", "--size", "64x36"], "C"),
    (["build-memory", "DS", "-o", "c.npz", "--representation", "raw"], "c.npz"),
], ids=["folder", "file"])
def test_two_concurrent_writers(case, command, output):
    before = hashes(*inputs(case))
    procs = [start(command, case) for _ in range(2)]
    outputs = [p.communicate(timeout=60) for p in procs]
    results = [subprocess.CompletedProcess(p.args, p.returncode, out, err) for p, (out, err) in zip(procs, outputs)]
    codes = sorted(r.returncode for r in results)
    assert codes == [0, 1], [r.stderr for r in results]
    loser = next(r for r in results if r.returncode == 1)
    check_failure(loser, 1, [f"{output} already exists"], case, before, inputs(case))
    if output == "C":
        from famcli.dataset import Dataset

        assert len(Dataset.read(case / "C")) == 360
    else:
        from famcli.memory import load_memory

        assert load_memory(case / "c.npz").n_features_in_ == 64 * 36


# -- caps on sizes and counts, workers ---------------------------------------------------------------------


@pytest.fixture
def video(case) -> Path:
    path = case / "turn.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (32, 18))
    for k in range(4):
        writer.write(np.full((18, 32, 3), 40 * k, np.uint8))
    writer.release()
    return path


@pytest.mark.parametrize("command,words", [
    (["extract", "panorama", "pano.png", "-o", "OUT", "--size", "60000x40000"],
     ["60000x40000 pixels (2,400,000,000 pixels, 7.2 GB as RGB)", "limit of 67,108,864 pixels"]),
    (["extract", "panorama", "pano.png", "-o", "OUT", "--step", "0.0001"],
     ["3,600,000 views", "limit of 1,000,000 frames"]),
    (["simulate", "homing", "photo-room", "--route", "straight", "-o", "OUT", "--size", "50000x30000"],
     ["50000x30000 pixels", "limit of 67,108,864 pixels"]),
    (["extract", "video", "turn.mp4", "-o", "OUT", "--size", "100000x100000"],
     ["100000x100000 pixels", "limit of 67,108,864 pixels"]),
    (["extract", "panorama", "pano.png", "-o", "OUT", "--size", "40x30", "--max-pixels", "1199"],
     ["40x30 pixels (1,200 pixels", "limit of 1,199 pixels"]),
], ids=["panorama-size", "panorama-step", "homing-size", "video-size", "max-pixels"])
def test_caps_refuse_before_work(case, video, command, words):
    before = hashes(*inputs(case), video)
    t0 = time.monotonic()
    result = run(command, cwd=case)
    check_failure(result, 1, words, case, before, [*inputs(case), video])
    assert not (case / "OUT").exists()
    assert time.monotonic() - t0 < 20  # refused up front, not after minutes of work


def test_raised_cap_allows_the_frame(case):
    result = run(["extract", "panorama", "pano.png", "-o", "OUT", "--size", "40x30", "--max-pixels", "1200",
                  "--step", "90"], cwd=case)
    assert result.returncode == 0, result.stderr
    assert cv2.imread(str(case / "OUT" / "frames" / "pano_0000.png")).shape == (30, 40, 3)


def test_sweep_with_more_jobs_than_points_finishes(case):
    result = run(["-q", "sweep", "-o", "S", "--param", "step=30,60", "--jobs", "5000", "--",
                  "analyze", "rotation", "DS", "--representations", "raw"], cwd=case, timeout=120)
    assert result.returncode == 0, result.stderr
    import pandas as pd

    table = pd.read_csv(case / "S" / "table.csv")
    assert sorted(table["point"].unique()) == [0, 1] and sorted(table["step"].unique()) == [30, 60]


# -- an output over an input, in a real process --------------------------------------------------------------


@pytest.mark.parametrize("command,words", [
    (["analyze", "rotation", "DS", "-o", "DS", "--overwrite"], ["the output DS is the input DS"]),
    (["score", "mem.npz", "DS", "-o", "mem.npz", "--overwrite"], ["the output mem.npz is the input mem.npz"]),
    (["analyze", "rotation", "DS", "-o", "DS/sub"], ["the output DS/sub lies inside the input DS"]),
], ids=["analyze-is", "score-is", "analyze-inside"])
def test_output_over_an_input(case, command, words):
    before = hashes(*inputs(case))
    result = run(command, cwd=case)
    check_failure(result, 1, words, case, before, inputs(case))
    check_failure(result, 1, words, case / "DS", before, inputs(case))


@pytest.fixture(scope="module")
def long_route(tmp_path_factory) -> Path:
    """REF and QRY, two 1,500-frame traversals of 32×24 frames: a route run of several seconds."""
    from famcli.camera import Camera
    from famcli.dataset import DatasetWriter

    root = tmp_path_factory.mktemp("route-faults")
    rng = np.random.default_rng(0)
    for name in ("REF", "QRY"):
        with DatasetWriter(root / name, camera=Camera(32, 24, 90.0)) as w:
            for k in range(1500):
                w.add(rng.integers(0, 256, (24, 32, 3), dtype=np.uint8), sequence="r", x=0.1 * k, y=0.0)
    return root


@pytest.mark.parametrize("name", list(SIGNALS))
def test_signal_mid_route_removes_the_matrix_and_the_output(long_route, tmp_path, name):
    """Issue 30: a signal while analyze route scores leaves neither the output folder nor the --matrix file."""
    signum, code = SIGNALS[name]
    for d in ("REF", "QRY"):
        shutil.copytree(long_route / d, tmp_path / d)
    before = hashes(tmp_path / "REF", tmp_path / "QRY")
    speeds = ",".join(f"{v:.2f}" for v in np.linspace(0.5, 1.5, 51))
    proc = start(["analyze", "route", "REF", "QRY", "-o", "OUT", "--tolerance-frames", "1", "--representations", "raw",
                  "--raw-size", "32x24", "--sequence-length", "100", "--speeds", speeds, "--matrix", "m.npy",
                  "--no-figures"], tmp_path)
    # the matrix's temporary file is empty until scoring begins: then it is mapped at its full size
    wait_for(lambda: any(p.name.startswith(".m.npy.tmp-") and p.stat().st_size > 0 for p in tmp_path.iterdir()), proc)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    result = subprocess.CompletedProcess(proc.args, proc.returncode, out, err)
    check_failure(result, code, ["aborted"], tmp_path, before, [tmp_path / "REF", tmp_path / "QRY"])
    assert not (tmp_path / "OUT").exists() and not (tmp_path / "m.npy").exists()
