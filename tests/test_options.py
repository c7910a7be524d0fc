"""The option vocabulary (famcli/cli/options.py): one name, type and help per concept; renamed options
keep working for one release; library parameter names are reported as the command's options."""

from __future__ import annotations

import contextlib
import io
import re

import click
import pytest
from conftest import assert_user_error

from famcli.cli.lazy import option_message
from famcli.cli.main import cli
from famcli.cli.options import RENAMES

# --- the command tree ------------------------------------------------------------------------------


def _leaves() -> dict[str, click.Command]:
    out = {}

    def walk(cmd, path):
        if isinstance(cmd, click.Group):
            ctx = click.Context(cmd)
            for name in cmd.list_commands(ctx):
                walk(cmd.get_command(ctx, name), path + (name,))
        else:
            out[" ".join(path)] = cmd

    walk(cli, ())
    return out


LEAVES = _leaves()


def _visible_options(cmd: click.Command) -> dict[str, click.Option]:
    return {o: p for p in cmd.params if isinstance(p, click.Option) and not p.hidden for o in p.opts if o.startswith("--")}


# --- renamed options: each old spelling works, warns once, and means what the new one means ----------

# (command, old spelling and value, new spelling and value, arguments the command needs), written out by hand.
ALIAS_CASES = {
    ("build-memory", "--kind"): (["--kind", "infomax"], ["--memory", "infomax"]),
    ("build-memory", "--novelty"): (["--novelty", "7"], ["--infomax-units", "7"]),
    ("build-memory", "--epochs"): (["--epochs", "9"], ["--infomax-epochs", "9"]),
    ("build-memory", "--size"): (["--size", "16x12"], ["--raw-size", "16x12"]),
    ("train-textons", "--textons"): (["--textons", "20"], ["--n-textons", "20"]),
    ("extract bag", "--format"): (["--format", "jpg"], ["--jpeg"]),
    ("datasets render", "--route-length"): (["--route-length", "3"], ["--route-length-m", "3"]),
    ("simulate homing", "--train-crop"): (["--train-crop", "0.2,0.8"], ["--crop", "0.2,0.8"]),
    ("simulate route", "--train-crop"): (["--train-crop", "full"], ["--crop", "full"]),
    ("simulate homing", "--z"): (["--z", "1.5"], ["--height", "1.5"]),
}
REQUIRED = {
    "build-memory": ["DS", "-o", "m.npz", "--representation", "raw"],
    "train-textons": ["DS", "-o", "t.npz"],
    "extract bag": ["run.bag", "-o", "out"],
    "datasets render": ["photo-room", "-o", "rec"],
    "simulate homing": ["photo-room", "--route", "straight", "-o", "out"],
    "simulate route": ["train", "-o", "out"],
}


def _parse(command: str, args: list[str]) -> tuple[dict, str]:
    """The parameters ``famcli COMMAND ARGS`` would run with (nothing runs), and what it printed on stderr."""
    cmd = LEAVES[command]
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        ctx = cmd.make_context(command, [*REQUIRED[command], *args])
    return dict(ctx.params), err.getvalue()


def test_every_rename_has_a_case():
    assert {(c, old) for c, old, _ in RENAMES} == set(ALIAS_CASES)


@pytest.mark.parametrize("command,old,new", RENAMES, ids=[f"{c}:{o}" for c, o, _ in RENAMES])
def test_old_spelling_works_and_warns(command, old, new):
    old_args, new_args = ALIAS_CASES[(command, old)]
    assert new_args[0] == new
    via_old, err_old = _parse(command, old_args)
    via_new, err_new = _parse(command, new_args)
    default, _ = _parse(command, [])
    assert via_old == via_new != default
    assert err_old.strip().splitlines() == [f"Warning: {old} is deprecated; use {new}"]
    assert err_new == ""
    # hidden: --help lists only the new spelling
    help_options = re.findall(r"--[\w-]+", LEAVES[command].get_help(click.Context(LEAVES[command])))
    assert new in help_options and old not in help_options


def test_old_spelling_with_a_bad_value_names_what_the_user_typed(cli):
    r = cli("simulate", "homing", "photo-room", "--route", "straight", "-o", "x", "--train-crop", "0.5,0.2")
    assert_user_error(r, "'--train-crop'", "0 <= x0 < x1 <= 1, got 0.5,0.2")
    assert r.exit_code == 2  # a value the option parser refuses: a command-line mistake


# --- one concept, one name, type and help ----------------------------------------------------------

# Options whose help legitimately says something per command, and why.
PER_COMMAND = {
    "--output": "says what that command writes",
    "--size": "the frames are extracted, rendered, or the simulated camera's",
    "--every": "simulate route stores every N-th frame and walks the others (at least 2)",
    "--patches-per-image": "train-textons samples patches for k-means; the model commands encode with them",
    "--name": "names what the command creates",
    "--heading": "the heading of rendered stills, or of the analysed views",
    "--fps": "the frame rate written (render) or sampled (extract video)",
    "--placements": "each source's placement CSV has its own columns",
    "--place": "extract video labels a video's place; build-memory and score select frames by place",
    "--gray": "train-textons' --gray/--color is the patches' colour, not the frames written",
    "--color": "the other half of train-textons' --gray/--color",
    "--cache": "datasets fetch/list keep downloads there (the OS cache by default); analyze route keeps encoded frames "
               "there only when given one",
    "--matrix": "score's matrix is frames × stored views; analyze route's queries × reference frames",
    "--metric": "score applies it to rotation scans; analyze route to every query and reference pair",
}


def _help_stem(help_text: str) -> str:
    """The help without what differs only in its default (after ';' or '[default:')."""
    return re.split(r";| \[default:", help_text or "")[0].strip().rstrip(".")


def _type_signature(param: click.Option) -> tuple:
    t = param.type
    bounds = tuple(getattr(t, k, None) for k in ("min", "max", "min_open", "max_open"))
    name = type(t).__name__.removeprefix("Finite")  # the finite-number check subclasses click's float types
    return (name, bounds, param.is_flag, param.multiple)


def test_same_option_same_type_and_help_in_every_command():
    seen: dict[str, list[tuple[str, click.Option]]] = {}
    for path, cmd in LEAVES.items():
        for flag, param in _visible_options(cmd).items():
            seen.setdefault(flag, []).append((path, param))
    shared = {flag: uses for flag, uses in seen.items() if len(uses) > 1}
    assert {"--memory", "--textons", "--raw-size", "--infomax-units", "--learning-rate", "--seed", "--jobs",
            "--overwrite", "--output", "--crop", "--representations"} <= set(shared)
    problems = []
    for flag, uses in sorted(shared.items()):
        if flag in PER_COMMAND:
            continue
        types = {_type_signature(p) for _, p in uses}
        helps = {_help_stem(p.help) for _, p in uses}
        if len(types) > 1:
            problems.append(f"{flag}: types differ: " + "; ".join(f"{c}: {_type_signature(p)}" for c, p in uses))
        if len(helps) > 1:
            problems.append(f"{flag}: help differs: " + "; ".join(f"{c}: {p.help!r}" for c, p in uses))
    assert not problems, "\n".join(problems)


def test_memory_choices_share_the_three_memories():
    for path in ("build-memory", "analyze rotation", "analyze translation", "analyze route", "simulate homing",
                 "simulate route"):
        choices = set(_visible_options(LEAVES[path])["--memory"].type.choices)
        assert {"perfect", "infomax", "mb"} <= choices <= {"perfect", "infomax", "mb", "both"}, path


MODEL_OPTIONS = {"--memory", "--crop", "--raw-size", "--edges-size", "--textons", "--patches-per-image",
                 "--infomax-units", "--infomax-epochs", "--learning-rate", "--infomax-init", "--infomax-standardise",
                 "--seed"}


@pytest.mark.parametrize("path", ["build-memory", "analyze rotation", "analyze translation", "analyze route",
                                  "simulate homing", "simulate route"])
def test_every_command_that_builds_a_model_takes_the_model_options(path):
    options = set(_visible_options(LEAVES[path]))
    assert MODEL_OPTIONS <= options, sorted(MODEL_OPTIONS - options)
    assert len(options & {"--representation", "--representations"}) == 1


def test_textons_is_a_file_everywhere_and_n_textons_a_count():
    for path, cmd in LEAVES.items():
        opts = _visible_options(cmd)
        if "--textons" in opts:
            assert isinstance(opts["--textons"].type, click.Path), path
        if "--n-textons" in opts:
            assert isinstance(opts["--n-textons"].type, click.types.IntRange), path


# --- parsing in click types --------------------------------------------------------------------------


@pytest.mark.parametrize("args,expected", [
    (["--representations", "raw,hsv,raw"], "lists a representation twice"),
    (["--representations", "raw,colour"], "unknown representation 'colour'"),
    (["--representations", ","], "no representation given"),
    (["--smoothing-spans", "0,ten"], "not a comma-separated list of degrees"),
    (["--smoothing-spans", "0,-10"], "degrees must be >= 0, got -10"),
    (["--smoothing-spans", "0,inf"], "inf is not a finite number"),
    (["--raw-size", "64by36"], "'64by36' is not WxH"),
    (["--step", "0"], "'--step'"),
])
def test_analyze_rejects_malformed_values_before_reading_anything(cli, tmp_path, args, expected):
    # the dataset does not exist: a usage error must come first, naming the option
    r = cli("analyze", "rotation", tmp_path / "no-such-dataset", "-o", tmp_path / "out", *args)
    assert_user_error(r, expected)
    assert r.exit_code == 2 and not (tmp_path / "out").exists()  # the parser's: before the dataset is read


@pytest.mark.parametrize("args,expected", [
    (["--rate", "fast"], "'fast' is not a number of Hz, 'auto', 'thesis' or REP=HZ"),
    (["--rate", "raw=5,colour=2"], "unknown representation 'colour'"),
    (["--rate", "raw=5,raw=2"], "gives raw twice"),
    (["--rate", "raw=0"], "raw='0': the rate must be a positive"),
    (["--rate", "raw"], "is not a number of Hz"),
    (["--rate", "raw=5,=3"], "'=3' in 'raw=5,=3' is not REP=HZ"),
    (["--rate", "-5"], "positive, finite"),
    (["--rate", "nan"], "positive, finite"),
    (["--home", "1,inf"], "finite"),
    (["--start-offset", "1"], "is not X,Y"),
    (["--crop", "0.5"], "'0.5' is not 'centre-third', 'full' or two width fractions X0,X1"),
])
def test_simulate_rejects_malformed_values(cli, tmp_path, args, expected):
    r = cli("simulate", "homing", "photo-room", "--route", "straight", "-o", tmp_path / "out", *args)
    assert_user_error(r, expected)
    assert not (tmp_path / "out").exists()


def test_parsed_values():
    params, _ = _parse("simulate homing", ["--rate", "auto", "--home", "1.5,-2", "--crop", "centre-third",
                                            "--representations", " raw , hsv "])
    assert params["rate"] == "auto" and params["home"] == (1.5, -2.0) and params["crop"] == (1 / 3, 2 / 3)
    assert params["representations"] == ["raw", "hsv"]
    params, _ = _parse("simulate homing", ["--rate", "2.5", "--crop", "0.25,0.75"])
    assert params["rate"] == 2.5 and params["crop"] == (0.25, 0.75)
    params, _ = _parse("simulate homing", ["--rate", "raw=5, textons=auto,hsv=20.5"])
    assert params["rate"] == {"raw": 5.0, "textons": "auto", "hsv": 20.5}
    # the thesis's SmartUAV rates (§VII): textons ≈ 1 Hz, raw ≈ 5 Hz, HSV ≈ 20 Hz
    params, _ = _parse("simulate homing", ["--rate", "THESIS"])
    assert params["rate"] == {"raw": 5.0, "textons": 1.0, "hsv": 20.0}
    params, _ = _parse("simulate route", ["--crop", "FULL"])
    assert params["crop"] is None


# --- library parameters reported as the command's options --------------------------------------------


def test_parameter_names_become_the_commands_options():
    rotation, score, build = LEAVES["analyze rotation"], LEAVES["score"], LEAVES["build-memory"]
    diverged = "Infomax weights diverged at epoch 3: lower learning_rate (now 100)"
    assert option_message(diverged, "learning_rate", rotation) == \
        "Infomax weights diverged at epoch 3: lower --learning-rate (now 100)"
    # a command without the option keeps the library's words (no flag the user cannot give)
    assert option_message(diverged, "learning_rate", score) == diverged
    # names an option declares: n_novelty is --infomax-units, size is --raw-size in build-memory
    assert option_message("n_novelty must be at least 1", "n_novelty", build) == "--infomax-units must be at least 1"
    assert option_message("size 0x3 must be positive", "size", build) == "--raw-size 0x3 must be positive"
    # an option of that very name comes first (simulate homing has --size and --raw-size)
    assert option_message("size too small", "size", LEAVES["simulate homing"]) == "--size too small"
    # inside a path or a file name the word is not a parameter
    assert option_message("/data/size/a.png: size.csv is not size", "size", build) == \
        "/data/size/a.png: size.csv is not --raw-size"
    assert option_message("out/learning_rate.npz: learning_rate too large", "learning_rate", rotation) == \
        "out/learning_rate.npz: --learning-rate too large"
    # hidden (deprecated) spellings are never what an error names
    assert option_message("`n_textons` must be at least 1", "n_textons", LEAVES["train-textons"]) == \
        "--n-textons must be at least 1"


def test_library_errors_reach_the_user_as_options(cli, tmp_path):
    # render's library checks name its layout's parameters; the command reports its options
    r = cli("datasets", "render", "photo-room", "-o", tmp_path / "rec", "--grid", "5", "--spacing", "5")
    assert_user_error(r, "--spacing", "use a --spacing of at most 2.38")
    r = cli("datasets", "render", "photo-room", "-o", tmp_path / "rec", "--quality", "0")
    assert_user_error(r, "--quality must be within 1–100, got 0")
    # sweep's grid is parsed by the library; its error names --param
    r = cli("sweep", "-o", tmp_path / "s", "--param", "raw-size", "--", "analyze", "rotation", "ds")
    assert_user_error(r, "--param 'raw-size' is not NAME=V1,V2,…")
    r = cli("sweep", "-o", tmp_path / "s", "--param", "step=5", "--param", "step=10", "--", "analyze", "rotation", "ds")
    assert_user_error(r, "--param step is given twice")
    assert not (tmp_path / "rec").exists() and not (tmp_path / "s").exists()


# --- the model options reach the model ------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_turn(tmp_path_factory, shared):
    """One real place: 12 views 32×18, every 30°, cut from a Poly Haven panorama."""
    from conftest import run_cli

    out = tmp_path_factory.mktemp("turn") / "turn"
    r = run_cli("--quiet", "extract", "panorama", shared("polyhaven-hdri/lebombo_1k.hdr"), "-o", out, "--step", "30",
                "--size", "32x18")
    assert r.exit_code == 0, r.stderr
    return out


def test_analyze_passes_the_infomax_options_to_the_memory(cli, small_turn, tmp_path):
    import json

    out = tmp_path / "rot"
    r = cli("--quiet", "analyze", "rotation", small_turn, "-o", out, "--representations", "raw", "--step", "30",
            "--smoothing-spans", "0", "--memory", "infomax", "--infomax-units", "7", "--infomax-epochs", "3",
            "--learning-rate", "0.002", "--seed", "4")
    assert r.exit_code == 0, r.stderr
    model = json.loads((out / "run.json").read_text())["parameters"]["models"]["raw"]
    memory = {k: model["memory"][k] for k in ("kind", "n_novelty", "epochs", "learning_rate", "random_state")}
    assert memory == {"kind": "infomax", "n_novelty": 7, "epochs": 3, "learning_rate": 0.002, "random_state": 4}
    # Infomax without --raw-size sees the thesis's 16x12
    assert model["representation"]["size"] == [16, 12]
    # an η that makes the weights overflow is reported with this command's option
    r = cli("analyze", "rotation", small_turn, "-o", tmp_path / "bad", "--representations", "raw", "--step", "30",
            "--smoothing-spans", "0", "--memory", "infomax", "--learning-rate", "1e12", "--infomax-epochs", "50")
    assert_user_error(r, "diverged", "--learning-rate")
    assert r.exit_code == 1 and not (tmp_path / "bad").exists()


def test_simulate_passes_the_edges_size_and_crop_to_the_model(cli, tmp_path):
    import json

    out = tmp_path / "h"
    r = cli("--quiet", "simulate", "homing", "photo-room", "--route", "straight", "-o", out, "--size", "48x24",
            "--route-length-m", "3", "--home", "-2,0", "--representations", "edges", "--edges-size", "20x10",
            "--crop", "0.25,0.75")
    assert r.exit_code == 0, r.stderr
    (model,) = json.loads((out / "run.json").read_text())["parameters"]["models"].values()
    assert model["representation"]["size"] == [20, 10] and model["crop"] == [0.25, 0.75]
