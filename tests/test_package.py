"""The package as an index sees it (issue 16, items 10–12): licence, metadata, one version, types, pins.

- The installed metadata has an SPDX licence with its file, classifiers, keywords, authors and a URL,
  and its version is ``famcli.__version__`` (pyproject.toml declares the version dynamic, no second copy).
- ``py.typed`` ships: mypy run on a small user script sees famcli's own annotations (revealed types
  name famcli's classes; a wrong assignment is an error, not ``Any``).
- ``run.json`` and the memory and dictionary headers record the versions of the dependencies that can
  change a number, checked against each module's own ``__version__`` (not the metadata famcli reads).
- ``constraints.txt`` pins every declared dependency to a version inside its declared bound, and the
  Makefile's install uses it.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
from packaging.requirements import Requirement
from packaging.version import Version

import famcli

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_metadata_licence_version_and_classifiers():
    md = metadata.metadata("famcli")
    assert md["License-Expression"] == "MIT" and md.get_all("License-File") == ["LICENSE"]
    licence = (ROOT / "LICENSE").read_text()
    assert licence.startswith("MIT License\n") and "Permission is hereby granted, free of charge" in licence
    assert md["Version"] == famcli.__version__
    assert "version" not in PYPROJECT["project"] and PYPROJECT["project"]["dynamic"] == ["version"]
    assert PYPROJECT["tool"]["hatch"]["version"]["path"] == "famcli/__init__.py"
    classifiers = md.get_all("Classifier")
    assert "Typing :: Typed" in classifiers and "Intended Audience :: Science/Research" in classifiers
    # The Python version classifiers name what CI runs, and the running interpreter is one of them.
    here = f"Programming Language :: Python :: {sys.version_info.major}.{sys.version_info.minor}"
    assert here in classifiers
    assert md["Author"] and "visual homing" in md["Keywords"].split(",")
    assert any(url.split(", ")[1].startswith("https://") for url in md.get_all("Project-URL"))


def test_version_option_prints_the_one_version(cli):
    result = cli("--version")
    assert result.exit_code == 0 and result.stdout.strip().endswith(famcli.__version__)


def test_mypy_sees_famcli_types(tmp_path):
    """A user's script type-checked against the installed famcli: types come through, not Any."""
    assert (ROOT / "famcli" / "py.typed").is_file()
    script = tmp_path / "user_script.py"
    script.write_text(textwrap.dedent("""\
        import numpy as np
        from famcli.memory import PerfectMemory, load_memory
        from famcli.analysis.rotation import peak_ratio

        memory = PerfectMemory().fit(np.zeros((3, 4), dtype=np.float32))
        reveal_type(memory)
        reveal_type(load_memory("memory.npz"))
        reveal_type(peak_ratio(np.zeros(72)))
        familiarity: str = memory.score_samples(np.zeros((1, 4)))
    """))
    proc = subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", str(tmp_path / "cache"),
                           "--no-error-summary", "--hide-error-context", script.name],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    lines = proc.stdout.splitlines()
    revealed = [re.search(r'Revealed type is "(.*)"', line).group(1) for line in lines if "Revealed type" in line]
    assert revealed == ["famcli.memory.perfect.PerfectMemory", "famcli.memory.base.Memory", "float"], proc.stdout
    errors = [line for line in lines if ": error:" in line]
    assert len(errors) == 1 and "user_script.py:9:" in errors[0] and "[assignment]" in errors[0], proc.stdout
    assert proc.returncode == 1


#: Distribution → the module whose own ``__version__`` says which version is imported.
MODULES = {"numpy": "numpy", "scipy": "scipy", "opencv-python-headless": "cv2", "scikit-learn": "sklearn",
           "scikit-image": "skimage", "pillow": "PIL", "pandas": "pandas", "qoi": None, "rosbags": None,
           "rosbags-image": None}


def _check_dependencies(deps: dict) -> None:
    import importlib

    for dist, module in MODULES.items():
        assert dist in deps, f"{dist} not recorded"
        if module is None:
            assert deps[dist] == metadata.version(dist)
            continue
        imported = importlib.import_module(module).__version__
        # OpenCV's wheel adds a build number to the library's version (5.1.0.95 for cv2 5.1.0).
        assert deps[dist] == imported or deps[dist].startswith(imported + "."), (dist, deps[dist], imported)
    from threadpoolctl import threadpool_info

    blas = [lib for lib in threadpool_info() if lib["user_api"] == "blas"]
    # Each BLAS loaded when the record was made (importing more packages since may load more).
    loaded = {(b["internal_api"], b["version"]) for b in blas}
    assert deps["blas"] and {(b["internal_api"], b["version"]) for b in deps["blas"]} <= loaded
    assert all(isinstance(b["num_threads"], int) and b["num_threads"] >= 1 and b["version"] for b in deps["blas"])


def test_run_json_records_dependency_versions(tmp_path):
    from famcli.infra.provenance import write_run_json

    run = json.loads(write_run_json(tmp_path, command="famcli test", parameters={"a": 1}).read_text())
    _check_dependencies(run["dependencies"])
    assert run["famcli_version"] == famcli.__version__


def test_memory_and_dictionary_headers_record_dependency_versions(tmp_path):
    from famcli.features import TextonDictionary
    from famcli.memory import Infomax, PerfectMemory

    rng = np.random.default_rng(0)
    for mem in (PerfectMemory().fit(rng.random((4, 6))), Infomax(n_novelty=3, epochs=2).fit(rng.random((4, 6)))):
        path = mem.save(tmp_path / f"{mem.kind}.npz")
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(bytes(z["header"]).decode())
        _check_dependencies(header["dependencies"])
        assert header["famcli_version"] == famcli.__version__
        type(mem).load(path)  # still loads
    images = rng.integers(0, 256, (2, 12, 12), dtype=np.uint8)
    d = TextonDictionary(n_textons=3, patch_size=3, patches_per_image=20, n_init=1).fit(images)
    with np.load(d.save(tmp_path / "d.npz"), allow_pickle=False) as z:
        header = json.loads(str(z["header"][()]))
    _check_dependencies(header["dependencies"])
    TextonDictionary.load(tmp_path / "d.npz")


def _pins() -> dict[str, Version]:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"constraints.txt line {line!r} is not NAME==VERSION"
            pins[_norm(name)] = Version(version)
    return pins


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_constraints_pin_every_dependency_within_its_declared_bound():
    pins = _pins()
    declared = PYPROJECT["project"]["dependencies"] + PYPROJECT["project"]["optional-dependencies"]["test"]
    for text in declared:
        req = Requirement(text)
        name = _norm(req.name)
        assert name in pins, f"constraints.txt does not pin {req.name}"
        assert req.specifier.contains(pins[name]), f"{req.name} pinned to {pins[name]}, outside {req.specifier}"
    # Every dependency whose version run.json records is pinned.
    from famcli.infra.provenance import NUMERIC_DEPENDENCIES

    for names in NUMERIC_DEPENDENCIES:
        assert any(_norm(n) in pins for n in names.split("|")), names
    assert "famcli" not in pins


def test_constraints_match_this_environment_and_make_install_uses_them():
    """The pins are the installed versions (make install installed under them) and the Makefile passes them."""
    pins = _pins()
    for name in ("numpy", "opencv-python-headless", "scikit-learn", "scipy", "pandas"):
        assert Version(metadata.version(name)) == pins[name], name
    makefile = (ROOT / "Makefile").read_text()
    install = [line for line in makefile.splitlines() if "pip install" in line and "-e '.[test]'" in line]
    assert install and all("-c constraints.txt" in line for line in install)
    assert re.search(r"^\$\(STAMP\):.*\bconstraints\.txt\b", makefile, re.M)
FIGURE_MODULES = ["famcli.report.figures", "famcli.report.route_figures", "famcli.report.homing_figures",
                  "famcli.render", "famcli.report"]


def test_the_programs_exit_without_the_last_garbage_collection():
    # The famcli script and python -m famcli run main through run_as_program, which freezes the collector on
    # the way out: garbage in a reference cycle is then left to the operating system (its __del__ never runs),
    # while a plain exit collects it. Whatever way the entry ends (return, sys.exit, an exception), and the exit
    # status is the entry's.
    entry_points = metadata.entry_points(group="console_scripts", name="famcli")
    assert [e.value for e in entry_points] == ["famcli.cli.main:run_as_program"]
    assert "run_as_program()" in (ROOT / "famcli" / "__main__.py").read_text()
    program = textwrap.dedent("""
        import sys
        from famcli.cli.main import run_as_program
        class Cycle:
            def __del__(self):
                print("collected", flush=True)
        def entry():
            c = Cycle(); c.me = c; del c
            if sys.argv[2] == "exit": sys.exit(3)
            if sys.argv[2] == "raise": raise RuntimeError("boom")
        if sys.argv[1] == "program": run_as_program(entry)
        else: entry()
    """)
    for how, status in (("return", 0), ("exit", 3), ("raise", 1)):
        plain = subprocess.run([sys.executable, "-c", program, "plain", how], capture_output=True, text=True)
        frozen = subprocess.run([sys.executable, "-c", program, "program", how], capture_output=True, text=True)
        assert (plain.returncode, frozen.returncode) == (status, status), (plain.stderr, frozen.stderr)
        assert plain.stdout == "collected\n" and frozen.stdout == "", (how, plain.stdout, frozen.stdout)


def test_importing_the_library_leaves_the_matplotlib_backend_alone():
    """Item 7: a notebook's backend survives importing each of famcli's figure modules (one fresh interpreter,
    the backend read after every import)."""
    code = ("import matplotlib, importlib; matplotlib.use('svg')\n"
            f"for m in {FIGURE_MODULES!r}:\n"
            "    importlib.import_module(m); print(m, matplotlib.get_backend())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [w for m in FIGURE_MODULES for w in (m, "svg")]


def test_a_figure_is_pyplots_only_where_pyplot_is_in_use(tmp_path):
    """Without pyplot (the CLI) a plot is a bare Figure and pyplot is never imported; once a script or notebook
    has imported pyplot, a plot is one of pyplot's figures (it shows, and save_figure closes it)."""
    code = ("import sys, numpy as np, matplotlib; matplotlib.use('Agg')\n"
            "from famcli.report.figures import plot_mean_curves, save_figure\n"
            "curves = {'raw': np.random.default_rng(0).random((3, 12))}\n"
            "fig = plot_mean_curves(np.arange(0, 360, 30), curves)\n"
            "print(fig.canvas.manager is None, 'matplotlib.pyplot' in sys.modules)\n"
            "import matplotlib.pyplot as plt\n"
            "fig = plot_mean_curves(np.arange(0, 360, 30), curves)\n"
            "print(fig.number in plt.get_fignums(), end=' ')\n"
            "save_figure(fig, sys.argv[1]); print(fig.number in plt.get_fignums())\n")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "f.png")], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "False", "True", "False"]


def test_figure_formats_are_declared_once_for_the_cli_and_the_library():
    from famcli.cli.options import FIGURE_FORMATS as CLI_FORMATS
    from famcli.report.figures import FIGURE_FORMATS

    assert CLI_FORMATS == FIGURE_FORMATS == ("png", "svg", "pdf")


#: The public entry points whose docstrings carry an Examples section (run here as doctests).
DOCTEST_MODULES = ("famcli.analysis.curves", "famcli.features.base", "famcli.memory.perfect", "famcli.report.figures")


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_docstring_examples_run(name):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0 and result.failed == 0, result


# Rooms a person can read (docs/developing.md): no function over 80 lines of code (its docstring not
# counted) and no module over 650 lines, but for those listed here with the reason they stay whole.
FUNCTION_CODE_LINES = 80
MODULE_LINES = 650
LONG_MODULES = {
    "famcli/cli/options.py": "every option shared by two commands, defined once (one concept, one option name)",
}
LONG_FUNCTIONS: dict[str, str] = {}


def _code_lines(node) -> int:
    import ast

    lines = node.end_lineno - node.lineno + 1
    first = node.body[0] if node.body else None
    if isinstance(first, ast.Expr) and isinstance(getattr(first, "value", None), ast.Constant) \
            and isinstance(first.value.value, str):
        lines -= first.end_lineno - first.lineno + 1
    return lines


def test_modules_and_functions_stay_a_readable_size():
    import ast

    root = Path(__file__).resolve().parent.parent
    long_modules, long_functions = {}, {}
    for path in sorted((root / "famcli").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        text = path.read_text()
        if len(text.splitlines()) > MODULE_LINES:
            long_modules[rel] = len(text.splitlines())
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _code_lines(node) > FUNCTION_CODE_LINES:
                long_functions[f"{rel}:{node.name}"] = _code_lines(node)
    assert set(long_modules) <= set(LONG_MODULES), long_modules
    assert set(long_functions) <= set(LONG_FUNCTIONS), long_functions


def test_the_fast_loops_list_names_real_tests_and_leaves_every_file_some():
    """tests/heavy-tests.txt names only tests that exist, and the fast loop (neither slow nor listed) keeps tests
    of every test file."""
    from conftest import COLLECTED, HEAVY_TESTS

    files = {nodeid.split("::")[0] for nodeid in COLLECTED}
    on_disk = {p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").rglob("test_*.py")}
    if files != on_disk:
        pytest.skip("checked when every test file is collected (make test, make test-fast)")
    heavy = {line.strip() for line in HEAVY_TESTS.read_text().splitlines() if line.strip()}
    assert heavy <= set(COLLECTED), f"not tests any more: {sorted(heavy - set(COLLECTED))[:5]}"
    fast = {nodeid for nodeid, slow in COLLECTED.items() if not slow and nodeid not in heavy}
    assert {nodeid.split("::")[0] for nodeid in fast} == on_disk


def test_dask_timeout_default_is_declared_once_for_the_cli_and_the_library():
    from famcli.cli.options import DASK_TIMEOUT_DEFAULT
    from famcli.sweep import DASK_TIMEOUT

    assert DASK_TIMEOUT_DEFAULT == DASK_TIMEOUT == "10s"
