"""``make reproduce QUICK=1`` end to end (offline, nothing from ../shared), and the README's commands."""

from __future__ import annotations

import csv
import json
import re
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from famcli.errors import InputError
from famcli.reproduce import main, run, verify_results

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "results"
    run(out, quick=True)
    return out


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_quick_reproduce_report_is_complete(quick_results):
    out = quick_results
    assert verify_results(out) == []
    report = (out / "REPORT.md").read_text()
    for heading in ("## Rotation", "## Translation", "## Homing", "## Speed of each representation", "## Wall time"):
        assert heading in report
    # the thesis's own tables are set beside ours, cell for cell
    assert "| BoA average | 9.13% | 12.7% | 11.7% |" in report
    assert "| Photo room | 3 | 1 | 2 |" in report
    # Fig. 10 under both smoothing readings, and the paragraph that says which one rises and falls
    assert "fig10-both-readings.png" in report and "**Which smoothing reproduces Fig. 10.**" in report
    html = (out / "REPORT.html").read_text()
    assert html.count("data:image/png;base64,") == len(re.findall(r"!\[[^\]]*\]\([^)]+\.png\)", report))


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_quick_reproduce_tables_match_their_runs(quick_results):
    out = quick_results
    summary = json.loads((out / "rotation" / "summary.json").read_text())
    rows = {r[0]: r[1:] for r in csv.reader(open(out / "rotation" / "table.csv"))}
    assert rows["metric"] == ["raw", "textons", "hsv"]
    for k, rep in enumerate(rows["metric"]):
        per_place = [p["boa_pct"] for p in summary["per_place"][rep].values()]
        assert len(per_place) == 9  # QUICK renders a 3×3 grid
        # the table's BoA is the mean and sample s.d. (n − 1) of the places' BoAs
        assert float(rows["BoA average [%]"][k]) == pytest.approx(np.mean(per_place))
        assert float(rows["BoA std. dev. [%]"][k]) == pytest.approx(np.std(per_place, ddof=1))
        # a BoA is a whole number of 5° steps of the circle, between 2 steps and 100 %
        for boa in per_place:
            assert 2 * 5 / 360 * 100 - 1e-9 <= boa <= 100.0
            assert (boa / 100 * 72) == pytest.approx(round(boa / 100 * 72))
    # the report shows the analysis's own numbers
    report = (out / "REPORT.md").read_text()
    boa_rows = [line for line in (out / "rotation" / "table.md").read_text().splitlines() if line.startswith("| BoA")]
    assert len(boa_rows) == 2 and all(line in report for line in boa_rows)
    for png in (out / "rotation").glob("*.png"):
        img = cv2.imread(str(png))
        assert img is not None and img.std() > 5 and img.shape[0] > 200


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_quick_reproduce_homing_rates_and_success_intervals(quick_results):
    import pandas as pd

    out = quick_results
    report = (out / "REPORT.md").read_text()
    d = out / "homing" / "sports-hall-turns"
    trials = pd.read_csv(d / "trials.csv")
    # the thesis's rates (§VII): raw 5 Hz, textons 1 Hz, HSV 20 Hz, for both memories
    rates = trials.groupby("representation")["rate_hz"].unique()
    assert {k: list(v) for k, v in rates.items()} == {"raw": [5.0], "textons": [1.0], "hsv": [20.0]}
    run_json = json.loads((d / "run.json").read_text())
    assert run_json["parameters"]["route"]["home_m"] == [4.0, 12.0]
    z = 1.959964
    for (rep, mem), g in trials.groupby(["representation", "memory"]):
        k, n = int(g.success.sum()), len(g)
        # Wilson score interval by hand: (p + z²/2n ± z·√(p(1 − p)/n + z²/4n²)) / (1 + z²/n)
        p = k / n
        centre, half = p + z * z / (2 * n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        low, high = (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)
        row = f"| {rep} | {mem} | {g.rate_hz.iloc[0]:g} | {k}/{n} ({p:.0%}) | {low:.0%}–{high:.0%} |"
        assert row in report, row
    # the speed table: one control-loop step per model, its rate beside the thesis's
    assert "| raw | perfect | 22×36 px |" in report and "| ≈5 Hz |" in report and "| ≈1 Hz |" in report


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_verify_results_finds_blank_figures_and_empty_tables(quick_results, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(quick_results, copy, ignore=shutil.ignore_patterns("work"))
    fig = next((copy / "rotation").glob("*.png"))
    cv2.imwrite(str(fig), np.full((300, 400, 3), 255, np.uint8))
    report = copy / "REPORT.md"
    report.write_text(report.read_text() + "\n| a | b |\n|---|---|\n| x |  |\n")
    problems = verify_results(copy)
    assert any("blank" in p and fig.name in p for p in problems)
    assert any("empty cells" in p for p in problems)


def test_reproduce_never_deletes_a_folder_it_did_not_make(tmp_path):
    precious = tmp_path / "data"
    precious.mkdir()
    (precious / "flight.bag").write_text("keep me")
    with pytest.raises(InputError, match="not a famcli results folder"):
        run(precious, quick=True)
    assert (precious / "flight.bag").read_text() == "keep me"


def test_reproduce_command_line_errors_are_one_line(tmp_path, capsys):
    # `python -m famcli.reproduce` keeps famcli's error contract: one Error: line, exit 1 (2 for a
    # command-line mistake the option parser catches), no traceback
    precious = tmp_path / "data"
    precious.mkdir()
    (precious / "flight.bag").write_text("keep me")
    for argv, expected, code in ((["--out", str(precious), "--quick"], "is not a famcli results folder", 1),
                                 (["--out", str(tmp_path / "r"), "--data", str(tmp_path / "missing")], "'--data'", 2)):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == code
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines[-1].startswith("Error: ") and expected in lines[-1], lines
    assert (precious / "flight.bag").read_text() == "keep me" and not (tmp_path / "r").exists()


def test_readme_commands_are_makefile_targets():
    readme = (ROOT / "README.md").read_text().splitlines()
    # the README opens with the two commands, in a code block
    block = []
    in_block = False
    for line in readme[:12]:
        if line.startswith("```"):
            if in_block:
                break
            in_block = True
            continue
        if in_block:
            block.append(line.split("#")[0].strip())
    assert block[:2] == ["make reproduce", "make test"]
    targets = set(re.findall(r"^([a-z][\w-]*):", (ROOT / "Makefile").read_text(), flags=re.M))
    for cmd in re.findall(r"`?make ([a-z][\w-]*)", "\n".join(readme)):
        assert cmd in targets, f"README mentions make {cmd}, which the Makefile lacks"
    dry = subprocess.run(["make", "-n", "reproduce", "QUICK=1"], cwd=ROOT, capture_output=True, text=True)
    assert dry.returncode == 0 and "famcli.reproduce" in dry.stdout and "--quick" in dry.stdout
