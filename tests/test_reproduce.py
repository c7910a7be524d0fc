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

from famcli.infra.errors import InputError
from famcli.reproduce import main, run, verify_results

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def quick_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "results"
    # one process: the suite's two workers already fill both cores, and worker processes would add their
    # start-up (7 CPU-seconds of 64, measured) for nothing; the results do not depend on it (run's docstring)
    run(out, quick=True, n_jobs=1)
    return out


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_quick_reproduce_report_is_complete(quick_results):
    out = quick_results
    assert verify_results(out) == []
    report = (out / "REPORT.md").read_text()
    for heading in ("## Rotation", "## Translation", "## Homing", "## Speed of each representation", "## Wall time"):
        assert heading in report
    # every thesis number is set beside famcli's, one row each: Table III, Table I (both scenes), Table II
    assert "| metric | thesis | famcli (95 % CI) | agrees? |" in report
    for row in ("| BoA average, raw pixels | 9.13% | ", "| Local optima (translation), textons | 2 | ",
                "| BoA average, textons | 36.7% | ", "| Correlation std. dev., HSV | 0.037 | ",
                "| Local optima, photo room, raw pixels | 3 | ", "| Local optima, sports hall, textons | 5 | "):
        assert row in report, row
    # the setups under the tables name the table they describe, and the thesis's 231-vs-1 m slip
    assert "Table I (sports hall) setup (read from this run's run.json files): 3×5 = 15 places" in report
    assert "although the text says \"1 meter\"" in report
    assert "thesis's SmartUAV scene" not in report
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
    # the report's comparison shows the analysis's own per-place mean, inside its interval, at the
    # precision of that interval, and "agrees?" follows the rule from the printed numbers
    report = (out / "REPORT.md").read_text()
    thesis = {"raw": 9.13, "textons": 12.7, "hsv": 11.7}  # Table III, as printed
    tolerance = {"raw": 0.005, "textons": 0.05, "hsv": 0.05}
    for rep, label in (("raw", "raw pixels"), ("textons", "textons"), ("hsv", "HSV")):
        row = re.search(rf"^\| BoA average, {label} \| [\d.]+% \| ([\d.]+)% \(([\d.]+)–([\d.]+)\) \| (yes|no) \|$",
                        report, flags=re.M)
        assert row, label
        v, lo, hi = (float(x) for x in row.groups()[:3])
        decimals = len(row.group(1).partition(".")[2])
        mean = np.mean([p["boa_pct"] for p in summary["per_place"][rep].values()])
        assert v == pytest.approx(round(mean, decimals)) and lo <= v <= hi
        # the interval's half-width has its leading digit at the printed decimal (each bound rounded by ½ unit)
        unit = 10.0 ** -decimals
        assert (hi - lo) / 2 >= unit / 2 - 1e-9 and (decimals == 0 or (hi - lo) / 2 < 10.5 * unit)
        # agrees? by the rule (thesis ± half its last digit inside the interval), where rounding cannot decide
        t, tol, slack = thesis[rep], tolerance[rep], unit / 2
        if lo + slack <= t <= hi - slack:
            assert row.group(4) == "yes", label
        elif t < lo - slack - tol or t > hi + slack + tol:
            assert row.group(4) == "no", label
    for png in (out / "rotation").glob("*.png"):
        img = cv2.imread(str(png))
        assert img is not None and img.std() > 5 and img.shape[0] > 200


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_quick_reproduce_homing_rates_and_success_intervals(quick_results):
    import pandas as pd

    out = quick_results
    report = (out / "REPORT.md").read_text()
    study = out / "homing" / "sports-hall"
    for setup in ("thesis", "replicated"):
        d = study / setup / "turns"
        trials = pd.read_csv(d / "trials.csv")
        # the thesis's rates (§VII): raw 5 Hz, textons 1 Hz, HSV 20 Hz, for both memories
        rates = trials.groupby("representation")["rate_hz"].unique()
        assert {k: list(v) for k, v in rates.items()} == {"raw": [5.0], "textons": [1.0], "hsv": [20.0]}
        route = pd.read_csv(d / "route.csv")
        assert (route.x.iloc[0], route.y.iloc[0]) == (4.0, 12.0)  # the thesis's home, and the route starts there
        setup_json = json.loads((d / "run.json").read_text())["parameters"]["setup"]
        assert setup_json["camera_px"] == [240, 160]
        assert setup_json["noise_deg_per_sqrt_s"] == (0.0 if setup == "thesis" else 5.0)
    trials = pd.read_csv(study / "replicated" / "turns" / "trials.csv")
    # QUICK flies one replicated trial per model, and the report's words count them as they were flown
    assert set(trials.groupby(["representation", "memory"]).size()) == {1}
    assert "1 replicated trial per model" in report and not re.search(r"(?<![/\d])1 (replicated )?trials\b", report)
    z = 1.959964
    for (rep, mem), g in trials.groupby(["representation", "memory"]):
        # success within 1 m from the closest approach, its Wilson score interval by hand:
        # (p + z²/2n ± z·√(p(1 − p)/n + z²/4n²)) / (1 + z²/n)
        k, n = int((g.min_distance_m <= 1.0).sum()), len(g)
        p = k / n
        centre, half = p + z * z / (2 * n), z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        low, high = (centre - half) / (1 + z * z / n), (centre + half) / (1 + z * z / n)
        label = {"raw": "raw pixels", "textons": "textons", "hsv": "HSV"}[rep]
        row = re.search(rf"^\| turns \(Fig. 18\) \| {label} \| {mem} \|.*$", report, flags=re.M)
        assert row, (rep, mem)
        cells = [c.strip() for c in row.group(0).strip("|").split("|")]
        assert cells[6] == f"{k}/{n} ({low:.0%}–{high:.0%})", (rep, mem, cells)
    # the speed table: one control-loop step per model (the thesis's setup), its rate beside the thesis's
    assert "| raw | perfect | 16×32 px |" in report and "| ≈5 Hz |" in report and "| ≈1 Hz |" in report


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_quick_reproduce_first_screen_and_notes_are_true_of_the_run(quick_results):
    out = quick_results
    report = (out / "REPORT.md").read_text()
    first_screen = "\n".join(report.splitlines()[:8])
    # the tally of numbers counts the comparison rows below, and the tally of conclusions the table's verdicts
    rows = re.findall(r"^\|[^|\n]+\|[^|\n]+\|[^|\n]+\| (yes|no) \|$", report, flags=re.M)
    assert f"**Numbers:** {rows.count('yes')} of {len(rows)} " in first_screen
    claims = json.loads((out / "conclusions.json").read_text())
    verdicts = [c["verdict"] for c in claims]
    assert (f"of {len(claims)} qualitative claims of the thesis (§§V–IX), {verdicts.count('reproduced')} reproduced, "
            f"{verdicts.count('not reproduced')} not reproduced, {verdicts.count('cannot tell')} cannot tell") in first_screen
    for c in claims:
        assert f"| {c['claim']} ({c['section']}) | {c['evidence']} | {c['verdict']} |" in report
    assert "**Homing** (sports hall" in first_screen
    # every note names only what the run has: the photo room's photographs, its grid, the hall's routes' homes
    rec = json.loads((out / "work" / "recording" / "run.json").read_text())
    n_photos = rec["inputs"]["world"]["n_photos"]
    assert f"({n_photos} real photographs" in report and "nine photographs" not in report
    n_places = len(json.loads((out / "rotation" / "summary.json").read_text())["per_place"]["raw"])
    assert f"Table III setup (read from this run's run.json files): 3×3 = {n_places} places" in report
    assert "MP4" not in report.split("Table I (sports hall) setup")[1].split("\n")[0]  # its frames were a dataset
    assert "480×320 ablation" not in report  # QUICK runs no 480×320 renders
    route = (out / "homing" / "sports-hall" / "thesis" / "turns" / "route.csv").read_text().splitlines()[1].split(",")
    assert f"turns: home at ({float(route[0]):.2f}, {float(route[1]):.2f}) m" in report
    # the smoothing reading is worded as an inference where it is one
    assert "unit slip" not in report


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
    # a disagreement whose "why" line is gone is reported by name
    text = report.read_text()
    why = re.search(r"^- \*\*(.+?)\*\* \(thesis.*$\n", text, flags=re.M)
    assert why, "the quick report has a disagreement"
    report.write_text(text.replace(why.group(0), "", 1))
    assert f"a disagreement has no line saying why (or unexplained): {why.group(1)}" in verify_results(copy)
    # a first screen without its tallies, or a claim whose row is gone, is a problem too
    text = report.read_text()
    claim = json.loads((copy / "conclusions.json").read_text())[0]
    row = next(l for l in text.splitlines() if l.startswith(f"| {claim['claim']} ("))
    report.write_text(text.replace("**Numbers:**", "Numbers:", 1).replace(row + "\n", "", 1))
    problems = verify_results(copy)
    assert "the first screen of REPORT.md has no **Numbers:** tally" in problems
    assert f"the conclusions table lacks the claim or its verdict: {claim['claim']}" in problems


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
                                 (["--out", str(tmp_path / "r"), "--data", str(tmp_path / "missing")], "'--data'", 2),
                                 (["--out", str(tmp_path / "r"), "--jobs", "0"], "'--jobs'", 2)):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == code
        lines = capsys.readouterr().err.strip().splitlines()
        assert lines[-1].startswith("Error: ") and expected in lines[-1], lines
    assert (precious / "flight.bag").read_text() == "keep me" and not (tmp_path / "r").exists()


def test_reproduce_passes_its_jobs_to_run(tmp_path, monkeypatch):
    import famcli.reproduce as reproduce_module

    seen = {}
    monkeypatch.setattr(reproduce_module, "run", lambda out, **kw: seen.update(kw))
    main(["--out", str(tmp_path / "r"), "--quick", "--jobs", "3"])
    assert seen == {"quick": True, "data_dir": None, "keep_work": False, "n_jobs": 3}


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


@pytest.mark.slow  # a whole pipeline (make test runs it; -m 'not slow' skips it)
def test_quick_reproduce_sets_the_mushroom_body_beside_the_thesiss_memories(quick_results):
    """REPORT.md's section beyond the thesis: one row per memory, each BoA average the mean of its run's places
    (places.csv) with a bootstrap interval around it, and the words made from those numbers."""
    out = quick_results
    report = (out / "REPORT.md").read_text()
    section = report.split("## Beyond the thesis: the mushroom body beside perfect memory and Infomax", 1)[1]
    section = section.split("\n## ", 1)[0]
    folders = {"perfect memory": "perfect", "Infomax (M = 200, 500 epochs)": "infomax",
               "mushroom body, threshold (the paper's)": "mb-threshold", "mushroom body, top-k": "mb-top-k"}
    boas, intervals = {}, {}
    for label, key in folders.items():
        places = list(csv.DictReader(open(out / "memories" / f"rotation-{key}" / "places.csv")))
        assert len(places) == 9  # QUICK's 3×3 grid
        run_json = json.loads((out / "memories" / f"rotation-{key}" / "run.json").read_text())
        assert '"size": [36, 10]' in json.dumps(run_json)  # one input for every memory
        boas[label] = sum(float(p["boa_pct"]) for p in places) / len(places)
        row = next(line for line in section.splitlines() if line.startswith(f"| {label} |"))
        cell = row.split("|")[3].strip()
        value, low, high = (float(v) for v in re.match(r"([\d.]+) \[([\d.]+), ([\d.]+)\]", cell).groups())
        assert value == pytest.approx(boas[label], abs=0.05) and low <= value <= high
        intervals[label] = (low, high)
    p_low, p_high = intervals["perfect memory"]
    for label in ("mushroom body, threshold (the paper's)", "mushroom body, top-k"):
        low, high = intervals[label]
        apart = "do not overlap" if high < p_low or low > p_high else "overlap, so these places do not tell them apart"
        assert (f"{label}: BoA average {boas[label]:.1f} %, " in section
                and f"the perfect memory's {boas['perfect memory']:.1f} % (the intervals {apart})" in section)
    # Homing: the mushroom body's flights (memories/homing) beside the replicated raw-pixel flights of the study,
    # each "home" counted here from trials.csv (closest approach within 1 m).
    for route_dir in sorted((out / "memories" / "homing" / "mb-threshold").iterdir()):
        for memory, trials_csv, label in (
                ("mb", route_dir / "trials.csv", "mushroom body, threshold (raw 16×32)"),
                ("perfect", out / "homing" / "sports-hall" / "replicated" / route_dir.name / "trials.csv",
                 "perfect memory (raw 16×32)")):
            flights = [t for t in csv.DictReader(open(trials_csv)) if t["representation"] == "raw"
                       and t["memory"] == memory]
            home = sum(float(t["min_distance_m"]) <= 1.0 for t in flights)
            assert f"| {route_dir.name} | {label} | {home}/{len(flights)} |" in section
        run_json = json.loads((route_dir / "run.json").read_text())
        assert run_json["parameters"]["setup"]["memory_params"] == {"coding": "threshold"}
        model = run_json["parameters"]["models"]["raw/mb/window"]
        assert model["memory"]["coding"] == "threshold" and model["representation"]["size"] == [16, 32]
    assert "The mushroom body: on the turns route " in section
