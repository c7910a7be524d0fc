"""The one thread policy (famcli/infra/threads.py): --threads and $FAMCLI_THREADS limit every pool at once."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from famcli.infra import threads

FAMCLI = Path(sys.executable).with_name("famcli")


def _famcli(*args: str, threads_env: str | None = None, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("FAMCLI_THREADS", "FAMCLI_QUIET", "OMP_NUM_THREADS",
                                                             "OPENBLAS_NUM_THREADS", "OPENCV_FOR_THREADS_NUM")}
    env.setdefault("MPLCONFIGDIR", "/tmp")
    if threads_env is not None:
        env["FAMCLI_THREADS"] = threads_env
    return subprocess.run([str(FAMCLI), *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=120)


def _pools(report: dict) -> list[int]:
    """Every pool's threads in a thread report: each BLAS and OpenMP copy threadpoolctl finds, and OpenCV's."""
    return [lib["num_threads"] for lib in report["libraries"]] + [report["opencv"]]


@pytest.mark.parametrize("args, env, source", [
    (["--threads", "1"], None, "--threads"),
    ([], "1", "$FAMCLI_THREADS"),
    (["--threads", "1"], "2", "--threads"),  # the option over the environment
])
def test_the_policy_limits_every_pool(args, env, source):
    r = _famcli(*args, "doctor", "--json", threads_env=env)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)["threads"]
    assert report["policy"] == {"threads": 1, "source": source}
    # numpy's and OpenCV's OpenBLAS copies (two builds on this machine) and OpenCV's own loop pool
    assert len(report["libraries"]) >= 1 and _pools(report) == [1] * (len(report["libraries"]) + 1)


def test_without_a_policy_each_pool_keeps_its_default():
    report = json.loads(_famcli("doctor", "--json").stdout)["threads"]
    assert report["policy"]["threads"] is None and "default" in report["policy"]["source"]
    assert report["cpus"] == len(os.sched_getaffinity(0))
    assert report["opencv"] >= 1


@pytest.mark.parametrize("value", ["abc", "0", "-1", "1.5"])
def test_a_bad_environment_value_is_one_error_line(value):
    r = _famcli("doctor", threads_env=value)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        f"Error: $FAMCLI_THREADS must be a whole number of threads, at least 1, got {value!r}"]
    assert r.stdout == ""


def test_a_bad_option_value_is_one_error_line():
    r = _famcli("--threads", "0", "doctor")
    errors = [line for line in r.stderr.splitlines() if line.startswith("Error:")]
    assert r.returncode == 2 and errors == ["Error: Invalid value for '--threads': 0 is not in the range x>=1."]


def test_run_json_records_the_policy_and_the_pools(tmp_path):
    r = _famcli("--threads", "1", "-q", "datasets", "render", "photo-room", "-o", "rec", "--grid", "1",
                "--headings", "4", "--translation-grid", "1", "--routes", "none", "--size", "32x18", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    record = json.loads((tmp_path / "rec" / "run.json").read_text())["threads"]
    assert record["policy"] == {"threads": 1, "source": "--threads"}
    assert set(_pools(record)) == {1}


def test_workers_share_the_policy(monkeypatch):
    monkeypatch.setattr(threads, "_POLICY", {})
    assert threads.worker_threads(2) is None  # no policy: joblib's own share
    monkeypatch.setattr(threads, "_POLICY", {"threads": 4, "source": "test"})
    assert [threads.worker_threads(n) for n in (1, 2, 3, 4, 8)] == [4, 2, 1, 1, 1]


def _worker_limits(_):
    import numpy  # noqa: F401  (its BLAS, loaded in the worker, reads the worker's limits)
    from threadpoolctl import threadpool_info

    return os.environ.get("OMP_NUM_THREADS"), sorted({lib["num_threads"] for lib in threadpool_info()})


def test_joblib_workers_start_with_their_share(monkeypatch):
    from joblib import Parallel, delayed

    monkeypatch.setattr(threads, "_POLICY", {"threads": 4, "source": "test"})
    with threads.parallel_threads(2):
        got = Parallel(n_jobs=2)(delayed(_worker_limits)(i) for i in range(2))
    assert got == [("2", [2])] * 2


def test_set_threads_refuses_what_is_not_a_count():
    from famcli.infra.errors import ParameterError

    for bad in (0, -2, 1.5, True, "2"):
        with pytest.raises(ParameterError, match="whole number of at least 1"):
            threads.set_threads(bad)


def test_pools_loaded_before_the_policy_are_limited_too():
    """numpy's and OpenCV's BLAS and OpenCV's pool loaded first (as a notebook would), then set_threads(1):
    threadpoolctl and cv2.setNumThreads limit them in place; a library loaded after (scipy's BLAS) reads the
    variables."""
    code = ("import cv2, numpy; from famcli.infra.threads import set_threads, thread_report; "
            "before = [l['num_threads'] for l in thread_report()['libraries']] + [cv2.getNumThreads()]; "
            "set_threads(1); import scipy.linalg, json; "
            "print(json.dumps([before, thread_report()]))")
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS") and k != "OPENCV_FOR_THREADS_NUM"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    before, after = json.loads(r.stdout)
    assert max(before) == len(os.sched_getaffinity(0))  # each pool's default: every CPU
    assert after["policy"] == {"threads": 1, "source": "set_threads"}
    assert len(after["libraries"]) > len(before) - 1  # scipy's own OpenBLAS build, loaded after the call
    assert _pools(after) == [1] * (len(after["libraries"]) + 1)
