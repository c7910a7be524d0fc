"""The fault harness: run real ``famcli`` processes on tiny generated inputs and check the error contract.

Every case checks, through :func:`check_failure`: the exit status; exactly one
``Error:`` line on stderr, holding the expected words; no traceback; no
temporary output (``.NAME.tmp-*``, ``.NAME.old-*``) left in the output's
folder; and every input file byte-identical afterwards (:func:`hashes`).
"""

from __future__ import annotations

import hashlib
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Iterable

import cv2
import numpy as np

FAMCLI = Path(sys.executable).with_name("famcli")


def famcli_env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("FAMCLI_QUIET", None)
    env.setdefault("MPLCONFIGDIR", "/tmp")
    return env


def start(args: Iterable[str | os.PathLike], cwd: Path, preexec_fn: Callable[[], None] | None = None) -> subprocess.Popen:
    """Start ``famcli ARGS`` (the venv's console script) with stdout/stderr captured as text.

    The child gets SIGINT's default disposition: a suite started in the background by a shell inherits
    SIGINT ignored, and Python then installs no KeyboardInterrupt handler, so Ctrl-C tests would test nothing.
    """
    def child_setup() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if preexec_fn is not None:
            preexec_fn()

    return subprocess.Popen([str(FAMCLI), *map(str, args)], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=famcli_env(), preexec_fn=child_setup)


def run(args: Iterable[str | os.PathLike], cwd: Path, preexec_fn: Callable[[], None] | None = None,
        timeout: float = 60) -> subprocess.CompletedProcess:
    proc = start(args, cwd, preexec_fn)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        # A hung child must not outlive its test (one stuck under `ulimit -v` in OpenBLAS's start-up spun
        # for 40 minutes, deaf to SIGTERM): kill it, then fail.
        proc.kill()
        proc.communicate()
        raise
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def hashes(*paths: Path) -> dict[str, str]:
    """SHA-256 of every file under ``paths`` (files or folders), keyed by path."""
    found = {}
    for root in paths:
        files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
        for f in files:
            found[str(f)] = hashlib.sha256(f.read_bytes()).hexdigest()
    assert found, f"no input files under {paths}"
    return found


def temporaries(folder: Path) -> list[str]:
    """famcli's temporary outputs (``.NAME.tmp-…``, ``.NAME.old-…``) in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") and (".tmp-" in p.name or ".old-" in p.name))


def error_lines(stderr: str) -> list[str]:
    """Lines starting ``Error:`` (a progress bar redraws with carriage returns, so those split lines too)."""
    return [line for line in re.split(r"[\r\n]", stderr) if line.startswith("Error:")]


def check_failure(result: subprocess.CompletedProcess, exit_code: int, words: Iterable[str], out_folder: Path,
                  inputs_before: dict[str, str] | None = None, inputs: Iterable[Path] = ()) -> str:
    """The error contract of one failed run; returns its ``Error:`` line."""
    assert result.returncode == exit_code, (result.returncode, result.stderr)
    errors = error_lines(result.stderr)
    assert len(errors) == 1, result.stderr
    line = errors[0]
    for word in words:
        assert word in line, (word, line)
    assert "Traceback" not in result.stderr, result.stderr
    assert temporaries(out_folder) == [], temporaries(out_folder)
    if inputs_before is not None:
        assert hashes(*inputs) == inputs_before
    return line


def wait_for(condition: Callable[[], bool], proc: subprocess.Popen, timeout: float = 30) -> None:
    """Poll until ``condition()`` holds (fails if ``proc`` ends first)."""
    t0 = time.monotonic()
    while not condition():
        assert proc.poll() is None, f"famcli ended before the fault: {proc.communicate()}"
        assert time.monotonic() - t0 < timeout, "the fault point was never reached"
        time.sleep(0.02)


def frames_in_temporary(folder: Path, name: str) -> int:
    """Frames written so far into the temporary folder of output ``name``."""
    tmp = [p for p in folder.glob(f".{name}.tmp-*") if p.is_dir()]
    return len(list((tmp[0] / "frames").glob("*.png"))) if tmp and (tmp[0] / "frames").is_dir() else 0


def signal_mid_run(args, cwd: Path, name: str, signum: int, min_frames: int = 5) -> subprocess.CompletedProcess:
    """Start famcli, wait until it has written ``min_frames`` frames into its temporary output, send ``signum``."""
    proc = start(args, cwd)
    wait_for(lambda: frames_in_temporary(cwd, name) >= min_frames, proc)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def write_panorama(path: Path, width: int = 512, seed: int = 0) -> Path:
    """A smooth random 2:1 equirectangular panorama (PNG), so that views differ with heading."""
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 256, size=(8, 16, 3), dtype=np.uint8)
    pano = cv2.resize(small, (width, width // 2), interpolation=cv2.INTER_CUBIC)
    assert cv2.imwrite(str(path), pano)
    return path


def file_size_limit(n_bytes: int) -> Callable[[], None]:
    """A ``preexec_fn`` setting the file-size limit (``ulimit -f``) of the child."""
    import resource

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, n_bytes))

    return limit


SIGNALS = {"SIGINT": (signal.SIGINT, 130), "SIGTERM": (signal.SIGTERM, 143)}


def check_failure_of_result(result, code: int, words, folder: Path, before=None, inputs=()) -> str:
    """:func:`check_failure` for an in-process run (conftest's CliRunner result)."""
    done = subprocess.CompletedProcess([], result.exit_code, result.stdout, result.stderr)
    return check_failure(done, code, words, folder, before, inputs)


def write_halves_png(path: Path, value: int = 90, size=(32, 18)) -> Path:
    """A small PNG, left half ``255 - value``, right half ``value``: frames that tell apart."""
    img = np.full((size[1], size[0], 3), value, np.uint8)
    img[:, : size[0] // 2] = 255 - value
    assert cv2.imwrite(str(path), img)
    return path
