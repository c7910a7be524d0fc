"""Plugins by entry points (famcli/infra/plugins.py, docs/plugins.md): a real package, installed with pip.

The representation package is built from docs/plugins.md's own code, installed with pip into a folder of
the test environment (``--target``, put on ``PYTHONPATH`` for the famcli processes only, so the suite's
own registry stays famcli's), and used through ``famcli build-memory``. A second package holds a memory
plugin and three broken ones.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from conftest import ROOT

FAMCLI = [sys.executable, "-m", "famcli"]
PAGE = (ROOT / "docs" / "plugins.md").read_text()


def _fenced(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```$", PAGE, flags=re.S | re.M)


def _install(package: Path, site: Path) -> None:
    """``pip install`` the package folder into ``site`` (offline: its build backend is the environment's)."""
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                        "--no-index", "--target", str(site), str(package)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def _famcli(site: Path, *args, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([*FAMCLI, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env)


@pytest.fixture(scope="module")
def route(tmp_path_factory, shared) -> Path:
    """A dataset of 12 real views: 64×36, every 30° of a Poly Haven panorama."""
    from conftest import run_cli

    out = tmp_path_factory.mktemp("plugin-route") / "route"
    r = run_cli("--quiet", "extract", "panorama", shared("polyhaven-hdri/lebombo_1k.hdr"), "-o", out, "--step", "30",
                "--size", "64x36")
    assert r.exit_code == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """Both packages installed by pip into one folder: the docs page's representation, and a package with a
    memory plugin and three broken entry points."""
    root = tmp_path_factory.mktemp("plugins")
    module, _sketch = _fenced("python")
    (root / "columns" / "famcli_column_means").mkdir(parents=True)
    (root / "columns" / "famcli_column_means" / "__init__.py").write_text(module)
    (root / "columns" / "pyproject.toml").write_text(_fenced("toml")[0])
    (root / "extras" / "famcli_extras").mkdir(parents=True)
    (root / "extras" / "famcli_extras" / "__init__.py").write_text(textwrap.dedent('''
        from famcli.memory import PerfectMemory


        class MeanDistance(PerfectMemory):
            kind = "mean-distance"

            def score_samples(self, X):
                X = self._check_X(X)
                return -((X - self.vectors_.mean(axis=0)) ** 2).sum(axis=1)


        class NotARepresentation:
            name = "not-one"


        class WrongKind(PerfectMemory):
            kind = "other-name"
    '''))
    (root / "extras" / "pyproject.toml").write_text(textwrap.dedent('''
        [build-system]
        requires = ["setuptools>=61"]
        build-backend = "setuptools.build_meta"

        [project]
        name = "famcli-extras"
        version = "0.1"

        [project.entry-points."famcli.memories"]
        mean-distance = "famcli_extras:MeanDistance"
        wrong-kind = "famcli_extras:WrongKind"

        [project.entry-points."famcli.representations"]
        not-one = "famcli_extras:NotARepresentation"
        missing = "famcli_extras_gone:Missing"
    '''))
    site = root / "site"
    for package in ("columns", "extras"):
        _install(root / package, site)
    return site


def _column_means(folder: Path, files) -> np.ndarray:
    """The page's representation worked out again: grey (OpenCV), INTER_AREA to 36×1, /255."""
    rows = []
    for f in files:
        grey = cv2.cvtColor(cv2.imread(str(folder / f), cv2.IMREAD_COLOR), cv2.COLOR_BGR2GRAY)
        rows.append(cv2.resize(grey, (36, 1), interpolation=cv2.INTER_AREA).ravel().astype(np.float32) / 255)
    return np.array(rows)


def test_the_pages_representation_plugin_builds_a_memory(site, route, tmp_path):
    from famcli.memory import load_memory

    example = re.search(r"^\$ (famcli build-memory .*)$", PAGE, flags=re.M).group(1).split()
    assert example[:3] == ["famcli", "build-memory", "route"]  # the page's command, on this test's route
    r = _famcli(site, *example[1:2], route, *example[3:], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "Warning" not in r.stderr.replace("Warning: plugin", "")  # the broken plugins warn; nothing else does
    assert "as a perfect memory of column-means (36 values per view)" in r.stderr
    mem = load_memory(tmp_path / "route-columns.npz")
    assert mem.representation == {"name": "column-means", "columns": 36}
    frames = pd.read_csv(route / "frames.csv", keep_default_na=False)
    np.testing.assert_allclose(mem.vectors_, _column_means(route, frames["file"]), atol=1e-7)


def test_a_memory_plugin_builds_and_scores(site, route, tmp_path):
    r = _famcli(site, "-q", "build-memory", route, "-o", "m.npz", "--representation", "raw", "--raw-size", "16x9",
                "--memory", "mean-distance", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = _famcli(site, "-q", "score", "m.npz", route, "-o", "scores.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    scores = pd.read_csv(tmp_path / "scores.csv", keep_default_na=False)
    with np.load(tmp_path / "m.npz") as z:
        stored = z["vectors"].astype(np.float64)
    # the stored vectors are the route's own: minus each one's squared distance to their mean
    want = -((stored - stored.mean(axis=0)) ** 2).sum(axis=1)
    np.testing.assert_allclose(scores["familiarity"], want, rtol=1e-5)


def test_broken_plugins_are_one_warning_each_and_famcli_goes_on(site, route, tmp_path):
    r = _famcli(site, "-q", "build-memory", route, "-o", "m.npz", "--representation", "raw", "--memory", "perfect",
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if line.startswith("Warning: plugin")]
    assert warnings == [
        "Warning: plugin 'missing' (famcli_extras_gone:Missing, entry point group famcli.representations) is "
        "ignored: it does not import (ModuleNotFoundError: No module named 'famcli_extras_gone')",
        "Warning: plugin 'not-one' (famcli_extras:NotARepresentation, entry point group famcli.representations) "
        "is ignored: it is not a subclass of famcli.features.base.Representation",
        "Warning: plugin 'wrong-kind' (famcli_extras:WrongKind, entry point group famcli.memories) is ignored: "
        "WrongKind.kind is 'other-name', not the entry point's name 'wrong-kind'",
    ], r.stderr
    assert "Traceback" not in r.stderr and (tmp_path / "m.npz").is_file()
    r = _famcli(site, "-q", "build-memory", route, "-o", "w.npz", "--representation", "raw", "--memory", "other-name",
                cwd=tmp_path)
    assert r.returncode == 2 and "'other-name' is not one of 'perfect', 'infomax', 'mb', 'mean-distance'" in r.stderr


def test_a_plugin_class_is_checked_before_it_is_registered():
    """In-process: famcli's own names cannot be taken over, and an abstract class is named for what it lacks."""
    from famcli.features.base import REGISTRY, Representation
    from famcli.features.raw import RawPixels
    from famcli.infra.plugins import check_plugin_class

    class Raw2(RawPixels):
        name = "raw"

    class Half(Representation):
        name = "half"

    registry = dict(REGISTRY)
    assert check_plugin_class("raw", Raw2, Representation, "name", registry) == (
        "the name 'raw' is taken by famcli.features.raw.RawPixels")
    assert check_plugin_class("half", Half, Representation, "name", registry) == (
        "test_a_plugin_class_is_checked_before_it_is_registered.<locals>.Half does not implement encode, get_params")
    assert check_plugin_class("raw", RawPixels, Representation, "name", registry) is None  # its own: accepted
    assert registry == REGISTRY
