"""famcli.reproduction: verdict rules, the homing study's setups and verdicts, notes generated from run.json.

Every expected value here is worked out by hand or from a published example, not read from famcli.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from famcli.reproduction.conclusions import (
    Evidence, Verdict, evaluate_claims, order_verdict, paired_difference, similar_verdict, tally, unpaired_difference,
)
from famcli.reproduction.homing_study import (
    StudyPlan, homing_summary, homing_tables, moved_by, newcombe_interval, rate_verdict, study_setups,
)


def test_newcombe_interval_matches_the_published_example():
    # Newcombe (1998), Statistics in Medicine 17:873, Table II example (a): 56/70 − 48/80, method 10: 0.0524 to 0.3339
    lo, hi = newcombe_interval(56, 70, 48, 80)
    assert lo == pytest.approx(0.0524, abs=5e-4) and hi == pytest.approx(0.3339, abs=5e-4)
    # identical samples: symmetric about 0
    lo, hi = newcombe_interval(4, 8, 4, 8)
    assert lo == pytest.approx(-hi)


def test_order_and_similar_verdicts_by_hand():
    assert order_verdict(0.1, 2.0) is Verdict.REPRODUCED
    assert order_verdict(-2.0, -0.1) is Verdict.NOT_REPRODUCED
    assert order_verdict(-0.1, 0.1) is Verdict.CANNOT_TELL
    assert similar_verdict(-1.0, 1.0, margin=5.0) is Verdict.REPRODUCED
    assert similar_verdict(6.0, 9.0, margin=5.0) is Verdict.NOT_REPRODUCED
    assert similar_verdict(-1.0, 7.0, margin=5.0) is Verdict.CANNOT_TELL


def test_differences_by_hand():
    a = {"p1": 3.0, "p2": 5.0, "p3": 7.0, "only-a": 100.0}
    b = {"p1": 1.0, "p2": 2.0, "p3": 3.0}
    m, lo, hi = paired_difference(a, b)
    assert m == pytest.approx((2 + 3 + 4) / 3)  # only the shared places
    assert 2.0 <= lo <= m <= hi <= 4.0  # each resampled mean lies within the differences' range
    m, lo, hi = unpaired_difference([1.0, 2.0, 3.0], [10.0, 10.0])
    assert m == pytest.approx(-8.0) and lo == pytest.approx(-9.0) and hi == pytest.approx(-7.0)


def _rotation(values_by_rep: dict[str, list[float]], metric: str = "boa_pct") -> dict:
    metrics = ("boa_pct", "peak_ratio", "correlation")
    return {rep: {f"p{i}": {m: (v if m == metric else 0.5) for m in metrics} for i, v in enumerate(vals)}
            for rep, vals in values_by_rep.items()}


def _claim(claims, words):
    return next(c for c in claims if words in c.claim)


def test_rotation_claims_follow_the_per_place_differences():
    rng = np.random.default_rng(0)
    hall_low_hsv = _rotation({"raw": list(30 + rng.normal(0, 1, 20)), "textons": list(31 + rng.normal(0, 1, 20)),
                              "hsv": list(7 + rng.normal(0, 1, 20))})
    claims = evaluate_claims(Evidence(rotation={"hall": hall_low_hsv}))
    assert _claim(claims, "HSV's BoA far below").verdict is Verdict.REPRODUCED
    # raw − textons ≈ −1 % with a tight interval: inside ±5 %
    assert _claim(claims, "Sports hall: raw pixels and textons have a similar BoA").verdict is Verdict.REPRODUCED
    hall_high_hsv = _rotation({"raw": [30.0] * 10, "textons": [31.0] * 10, "hsv": [45.0] * 10})
    claims = evaluate_claims(Evidence(rotation={"hall": hall_high_hsv}))
    assert _claim(claims, "HSV's BoA far below").verdict is Verdict.NOT_REPRODUCED
    # a claim whose scene the run lacks is "cannot tell", and says why
    real = _claim(claims, "Real imagery gives smaller BoAs")
    assert real.verdict is Verdict.CANNOT_TELL and "DATA=" in real.evidence
    counts = tally(claims)
    assert sum(counts.values()) == len(claims)


def _study(k_by_rep: dict[str, int], n: int = 8, setup: str = "replicated", route: str = "turns") -> pd.DataFrame:
    rows = []
    for rep, k in k_by_rep.items():
        rows.append({"setup": setup, "route": route, "representation": rep, "memory": "perfect", "n": n,
                     "rate_hz": 5.0, "min_distance_m": 0.4 if k else 5.0, "final_distance_m": 1.0,
                     "route_flown_share": 0.5, "mean_route_distance_m": 0.3, "path_length_m": 20.0,
                     "k_0.5m": k, "k_1m": k, "k_2m": k})
    return pd.DataFrame(rows)


def test_homing_claims_are_decided_by_wilson_intervals():
    # textons 8/8 (interval 68–100 %): home; raw 8/8 where the thesis says raw diverges: not reproduced;
    # HSV 4/8 (interval 22–78 %): cannot tell
    study = _study({"raw": 8, "textons": 8, "hsv": 4})
    claims = evaluate_claims(Evidence(homing=study))
    assert _claim(claims, "textons approximately reach home").verdict is Verdict.REPRODUCED
    assert _claim(claims, "raw pixels diverge").verdict is Verdict.NOT_REPRODUCED
    assert _claim(claims, "HSV approximately reaches home").verdict is Verdict.CANNOT_TELL
    assert "8/8 trials within 1 m" in _claim(claims, "textons approximately reach home").evidence


def test_rate_verdict_by_hand():
    assert rate_verdict(8, 8, "home") == "yes"      # Wilson 68–100 %
    assert rate_verdict(0, 8, "home") == "no"       # Wilson 0–32 %
    assert rate_verdict(4, 8, "home") == "unclear"  # 22–78 %
    assert rate_verdict(0, 8, "not home") == "yes"
    assert rate_verdict(8, 8, "rel") == "—"


def test_each_ablation_is_one_change_from_the_replicated_setup():
    setups = {s.name: s for s in study_setups(StudyPlan(trials=4))}
    base = setups["replicated"]
    bookkeeping = {"name", "label", "change", "memories", "routes", "trials"}
    one_change = {"camera-64x36": {"camera_px", "raw_px"}, "noise-per-step": {"noise_deg_per_sqrt_s", "noise_deg_per_step"},
                  "rate-5hz": {"rate"}, "textons-room": {"textons"}, "textons-fallback": {"textons"},
                  "no-photographs": {"world_options"}, "floor-50px": {"world_options"}, "raw-16x12": {"raw_px"}}
    for name, fields in one_change.items():
        s = setups[name]
        differ = {f.name for f in dataclasses.fields(s)
                  if f.name not in bookkeeping and getattr(s, f.name) != getattr(base, f.name)}
        assert differ == fields, name
        assert s.trials == base.trials and s.routes == ("turns",)
    # the thesis's runs: no noise, one flight; the replicated ones: the same with noise per unit time
    assert setups["thesis"].noise_deg_per_sqrt_s == 0 and setups["thesis"].noise_deg_per_step == 0
    assert setups["thesis"].trials == 1 and base.noise_deg_per_sqrt_s == 5.0
    assert setups["thesis"].camera_px == (240, 160) and setups["thesis"].raw_px == (16, 32)  # 48×32's centre third
    old = setups["famcli-0.1"]
    assert (old.camera_px, old.noise_deg_per_step, old.stop_radius_m, old.trials) == ((64, 36), 5.0, 1.0, 10)


def test_the_homing_summary_names_the_change_that_moves_a_disagreement():
    setups = study_setups(StudyPlan(trials=8, ablations=("camera-64x36",)))
    study = pd.concat([_study({"raw": 8, "textons": 8, "hsv": 8}),
                       _study({"raw": 8, "textons": 7, "hsv": 0}, setup="camera-64x36")], ignore_index=True)
    assert moved_by(study, setups, "hsv") == ["camera 64×36 (0/8)"]
    assert moved_by(study, setups, "textons") == []  # 7/8 against 8/8: Newcombe's interval holds 0
    assert moved_by(study, setups, "hsv", direction=+1) == []  # it lowers HSV's success, not raises it
    text = " ".join(homing_summary(study, setups))
    # raw pixels home 8/8 where the thesis says they diverge: the summary says famcli disagrees, and why not
    assert "famcli disagrees with the thesis" in text
    assert "raw pixels on the turns route (8/8 home, the thesis: not home); no ablation flown moves it" in text
    # a change that takes raw pixels to 0/8 moves that disagreement toward the thesis, and is named as such
    toward = pd.concat([_study({"raw": 8, "textons": 8, "hsv": 8}),
                        _study({"raw": 0, "textons": 8, "hsv": 8}, setup="camera-64x36")], ignore_index=True)
    assert ("raw pixels on the turns route (8/8 home, the thesis: not home); one change that moves it toward the "
            "thesis: camera 64×36 (0/8)") in " ".join(homing_summary(toward, setups))
    results, ablations = homing_tables(study, setups)
    assert "| camera 64×36 |" in ablations and "0/8; -100%" in ablations and "**moves**" in ablations


def _write_run(folder, **record):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "run.json").write_text(json.dumps(record))


def test_scene_note_says_what_the_run_json_records(tmp_path):
    from famcli.reproduction.notes import scene_setup_note

    world = {"name": "sports-hall", "size_m": [30, 60, 9], "n_photos": 7}
    layout = {"grid": [3, 5], "spacing_m": 2.5, "headings": 72, "translation_grid": [4, 6],
              "translation_spacing_m": None, "turns": "dataset", "supersample": 1}
    _write_run(tmp_path / "rec", inputs={"world": world}, summary={"translation_spacing_m": 1.5},
               parameters={"camera": {"width": 120, "height": 80}, "layout": layout})
    _write_run(tmp_path / "rot", parameters={"smoothing": "matlab", "representations": {
        "raw": {"size": [48, 32]}, "textons": {"patch_size": 5, "patches_per_image": None},
        "hsv": {"bins": 25, "min_saturation": 0.2}}})
    _write_run(tmp_path / "tr", parameters={"representations": {"raw": {"size": [64, 48]}}})
    note = scene_setup_note("Table X", tmp_path / "rec", tmp_path / "rot", tmp_path / "tr")
    assert "3×5 = 15 places 2.5 m apart" in note and "7 framed photographs" in note
    assert "written directly as a dataset of frames" in note and "MP4" not in note
    assert "all 116×76 = 8,816 5×5 patches of each 120×80 frame" in note  # (120 − 4) × (80 − 4)
    assert "translation 4×6 = 24 stills 1.5 m apart" in note and "raw pixels 64×48" in note
    # the same scene written as videos says so, and a sampled texton count is named as such
    layout["turns"], layout["supersample"] = "videos", 2
    _write_run(tmp_path / "rec", inputs={"world": world}, parameters={"camera": {"width": 120, "height": 80},
                                                                      "layout": layout})
    _write_run(tmp_path / "rot", parameters={"representations": {"textons": {"patch_size": 5, "patches_per_image": 500}}})
    note = scene_setup_note("Table X", tmp_path / "rec", tmp_path / "rot")
    assert "MP4 videos" in note and "rendered at 240×160 and area-averaged to 120×80" in note
    assert "a seeded random 500 of the 8,816" in note and "translation" not in note


def test_homing_note_reads_home_and_noise_from_the_run(tmp_path):
    from famcli.reproduction.notes import homing_setup_note

    d = tmp_path / "h"
    _write_run(d, inputs={"world": "photo-room"}, rates_hz={"raw/perfect/window": 5.0, "raw/infomax/window": 5.0},
               parameters={"world": {"name": "photo-room", "size_m": [10, 10, 3], "n_photos": 12},
                           "camera": {"width": 64, "height": 36},
                           "homing": {"noise_deg": 0.0, "noise_deg_per_sqrt_s": 5.0, "stop_radius_m": 0.5}})
    pd.DataFrame({"x": [1.5, 1.5, 1.5], "y": [-2.0, -1.0, 0.0], "distance_m": [0.0, 1.0, 2.0]}).to_csv(
        d / "route.csv", index=False)
    pd.DataFrame({"trial": [0, 1, 2, 0]}).to_csv(d / "trials.csv", index=False)
    note = homing_setup_note(d)
    assert "home at (1.50, -2.00) m, route 2.0 m" in note and "5°/√s" in note and "3 trial(s)" in note
    assert "raw pixels 5 Hz" in note and note.count("5 Hz") == 1 and "12 framed photographs" in note


def test_smoothed_peak_offset_by_hand(tmp_path):
    from famcli.report import smoothed_peak_offsets_deg

    # 8 headings 45° apart, trained at 180° (index 4). MATLAB smooth, span 3: index 4 → (0 + 10 + 9) / 3 = 6.33,
    # index 5 → (10 + 9 + 9) / 3 = 9.33, index 6 → 9, index 7 (an end) → 9: the peak moves one step, 45°.
    curve = [0, 0, 0, 0, 10, 9, 9, 9]
    rows = [{"place": "p", "representation": "raw", "heading_deg": 45.0 * i, "familiarity": v, "trained": i == 4,
             "smoothing_span_samples": 0} for i, v in enumerate(curve)]
    pd.DataFrame(rows).to_csv(tmp_path / "curves.csv", index=False)
    offsets = smoothed_peak_offsets_deg(tmp_path, [0, 3], "matlab")
    assert offsets == {"raw": {"0": 0.0, "3": 45.0}}


def test_hsv_histograms_by_hand():
    from famcli.reproduction.hsv_ablation import hsv_histograms

    # a 2×2 image: one pure red pixel (hue 0, value 255, saturation 1), three grey (saturation 0)
    img = np.full((1, 2, 2, 3), 128, np.uint8)
    img[0, 0, 0] = (255, 0, 0)
    h = hsv_histograms(img, bins=4)
    # famcli's normalisation: by the one pixel selected → hue bin 0 and value bin 3 hold 1 each
    assert h[0].tolist() == [1, 0, 0, 0, 0, 0, 0, 1]
    # by all pixels: a quarter each
    assert hsv_histograms(img, bins=4, by="all")[0].tolist() == [0.25, 0, 0, 0, 0, 0, 0, 0.25]
    # the bottom row only (no saturated pixel there): an empty histogram
    assert hsv_histograms(img, bins=4, rows=slice(1, 2))[0].tolist() == [0.0] * 8
    # threshold 0 keeps all four: hue 0 for all (grey has hue 0); value 128 → bin 2 (three), 255 → bin 3 (one)
    assert hsv_histograms(img, bins=4, min_saturation=0.0)[0].tolist() == [1, 0, 0, 0, 0, 0, 0.75, 0.25]


def test_spread_grid_lands_on_the_main_places():
    from famcli.reproduce import _spread_grid
    from famcli.render import grid_places

    for grid, spacing, n in (("11x21", 2.9, 3), ("9", 1.0, 3), ("5", 1.0, 3), ("3x5", 6.0, 3)):
        ab_grid, ab_spacing = _spread_grid(grid, spacing, n)
        nx, ny = (int(v) for v in (grid.split("x") * 2)[:2])
        ax, ay = (int(v) for v in ab_grid.split("x"))
        main = {(round(x, 6), round(y, 6)) for _, x, y in grid_places((nx, ny), spacing, (0.0, 0.0), "p")}
        ablation = {(round(x, 6), round(y, 6)) for _, x, y in grid_places((ax, ay), ab_spacing, (0.0, 0.0), "a")}
        assert ablation <= main, grid
        # spread: the ablation reaches the main grid's corners, not only its centre
        assert max(x for x, _ in ablation) == max(x for x, _ in main) and min(y for _, y in ablation) == min(
            y for _, y in main), grid
    assert _spread_grid("11x21", 2.9, 3) == ("3x5", pytest.approx(14.5))


def test_prune_work_keeps_provenance_and_removes_renders(tmp_path):
    from famcli.reproduce import _prune_work

    (tmp_path / "rec" / "rotation" / "frames").mkdir(parents=True)
    (tmp_path / "rec" / "rotation" / "frames" / "000001.png").write_bytes(b"x" * 100)
    (tmp_path / "rec" / "rotation" / "p0000.mp4").write_bytes(b"y" * 50)
    (tmp_path / "rec" / "run.json").write_text("{}")
    (tmp_path / "rec" / "rotation" / "frames.csv").write_text("file\n")
    (tmp_path / "textons.npz").write_bytes(b"z")
    assert _prune_work(tmp_path) == 150
    left = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file())
    assert left == ["rec/rotation/frames.csv", "rec/run.json", "textons.npz"]
    assert not (tmp_path / "rec" / "rotation" / "frames").exists()


def test_expected_warnings_are_said_once_and_counted():
    import logging

    from famcli.reproduce import _ExpectedWarnings

    f = _ExpectedWarnings()
    make = lambda msg, level=logging.WARNING: logging.LogRecord("famcli", level, "", 0, msg, (), None)
    first = make("representation: resizing 22x36 frames to 16x12 changes the aspect ratio (0.611 to 1.33)")
    assert f.filter(first) and "said once" in first.getMessage()
    assert not f.filter(make("representation: resizing 16x32 frames to 16x12 changes the aspect ratio (0.5 to 1.33)"))
    assert f.filter(make("something unexpected"))  # any other warning goes through, every time
    assert f.filter(make("representation: resizing 22x36 frames", logging.INFO))  # notes are not filtered
    assert f.counts["representation: resizing … frames to 16x12 changes the aspect ratio"] == 2


def test_tracking_and_final_error_are_decided_over_flights():
    # textons 0.1 m from the route in every flight, raw and HSV 0.5 m: textons track best on both routes;
    # HSV ends 0.2 m from home and textons 0.4 m on the turns route: "HSV's final error sometimes smaller" holds
    rows = []
    for route in ("turns", "alternating"):
        for rep, dist, final in (("raw", 0.5, 0.4), ("textons", 0.1, 0.4), ("hsv", 0.5, 0.2 if route == "turns" else 0.6)):
            for k in range(6):
                rows.append({"setup": "replicated", "route": route, "representation": rep, "memory": "perfect",
                             "trial": k, "mean_route_distance_m": dist + 0.01 * k, "final_distance_m": final + 0.01 * k})
    claims = evaluate_claims(Evidence(homing_trials=pd.DataFrame(rows)))
    tracking = _claim(claims, "Textons track the route best")
    assert tracking.verdict is Verdict.REPRODUCED and "turns: raw pixels − textons +0.40 m" in tracking.evidence
    assert _claim(claims, "final error from home sometimes smaller").verdict is Verdict.REPRODUCED
    # textons far from the route: contradicted
    for r in rows:
        if r["representation"] == "textons":
            r["mean_route_distance_m"] += 1.0
    assert _claim(evaluate_claims(Evidence(homing_trials=pd.DataFrame(rows))),
                  "Textons track the route best").verdict is Verdict.NOT_REPRODUCED


def test_slightly_worse_needs_a_small_gap_for_every_representation():
    def study(k_infomax):
        rows = []
        for rep, ki in k_infomax.items():
            for memory, k in (("perfect", 8), ("infomax", ki)):
                rows.append({"setup": "replicated", "route": "turns", "representation": rep, "memory": memory, "n": 8,
                             "rate_hz": 5.0, "min_distance_m": 0.4, "final_distance_m": 0.4, "route_flown_share": 1.0,
                             "mean_route_distance_m": 0.1, "path_length_m": 20.0, "k_0.5m": k, "k_1m": k, "k_2m": k})
        return pd.DataFrame(rows)

    # HSV's Infomax 0/8 against 8/8: Newcombe's interval of the gap (+68 % to +100 %) lies beyond ±25 %: not slight
    claim = _claim(evaluate_claims(Evidence(homing=study({"raw": 8, "textons": 8, "hsv": 0}))), "Infomax slightly worse")
    assert claim.verdict is Verdict.NOT_REPRODUCED
    # equal rates: "worse" is not shown and the ±32 % interval is not inside ±25 %: cannot tell
    claim = _claim(evaluate_claims(Evidence(homing=study({"raw": 8, "textons": 8, "hsv": 8}))), "Infomax slightly worse")
    assert claim.verdict is Verdict.CANNOT_TELL


def test_mushroom_body_homing_rows_by_hand(tmp_path):
    """Home = closest approach within 1 m; the mushroom body's flights pair with the replicated raw perfect memory's
    (the study's textons and ablation rows are left out), with Wilson's interval and Newcombe's difference."""
    from famcli.reproduction.homing_study import newcombe_interval
    from famcli.reproduction.memories_study import homing_rows

    route_dir = tmp_path / "mb-threshold" / "turns"
    route_dir.mkdir(parents=True)
    pd.DataFrame({"representation": "raw", "memory": "mb", "min_distance_m": [0.4, 0.9, 1.2, 3.0],
                  "route_flown_share": [1.0, 0.9, 0.8, 0.2]}).to_csv(route_dir / "trials.csv", index=False)
    (route_dir / "run.json").write_text(json.dumps({"parameters": {"setup": {"stop_radius_m": 0.5}}}))
    study = pd.DataFrame({
        "setup": ["replicated"] * 5 + ["replicated", "rate-5hz"],
        "route": "turns",
        "representation": ["raw"] * 4 + ["raw", "textons", "raw"],
        "memory": ["perfect"] * 4 + ["infomax", "perfect", "perfect"],
        "min_distance_m": [0.3, 0.45, 2.0, 5.0, 0.2, 0.1, 0.1],  # 2 of 4 perfect home; textons and rate-5hz ignored
        "route_flown_share": [1.0, 1.0, 0.5, 0.1, 1.0, 1.0, 1.0],
        "stop_radius_m": 0.5,
    })
    rows = {r["memory"]: r for r in homing_rows(tmp_path, study)}
    assert [(m, rows[m]["k"], rows[m]["n"]) for m in rows] == [("perfect", 2, 4), ("infomax", 1, 1), ("mb", 2, 4)]
    assert rows["mb"]["min_distance_m"] == pytest.approx((0.9 + 1.2) / 2)
    assert rows["perfect"]["flown_share"] == pytest.approx(0.75)
    # Wilson for 2 of 4 at 95 %: centre (2 + z²/2)/(4 + z²), half width z·√(4·½·½ + z²/4)/(4 + z²)
    z = 1.959963984540054
    centre, half = (2 + z * z / 2) / (4 + z * z), z * np.sqrt(1 + z * z / 4) / (4 + z * z)
    assert rows["mb"]["interval"] == pytest.approx((centre - half, centre + half))
    d, interval = rows["mb"]["minus_perfect"]
    assert d == 0 and interval == pytest.approx(newcombe_interval(2, 4, 2, 4))
