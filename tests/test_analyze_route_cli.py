"""``famcli analyze route`` end to end on traversals rendered in famcli's photo room."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from famcli.camera import Camera
from famcli.dataset import Dataset, DatasetWriter
from tests.conftest import run_cli

CAMERA = Camera(64, 36, 90.0)
N_FRAMES = 41  # a 4 m route, a frame every 0.1 m


@pytest.fixture(scope="module")
def traversals(tmp_path_factory) -> Path:
    """Traversals of one route: ref (z 1.5 m), same, low (z 1.2 m), shuffled, short (first 31 frames), …"""
    from famcli.routes import make_route
    from famcli.worlds import load_world

    root = tmp_path_factory.mktemp("route")
    world = load_world("photo-room")
    route = make_route("turns", length_m=4.0, spacing_m=0.1, start_m=(-2.0, -1.0), heading_deg=0.0,
                       bounds=world.bounds(), seed=1)
    assert len(route) == N_FRAMES
    views = {z: world.views(route.poses(z), CAMERA) for z in (1.5, 1.2)}
    shuffled = np.random.default_rng(0).permutation(N_FRAMES)

    def write(name, z=1.5, order=None, poses=True):
        order = np.arange(N_FRAMES) if order is None else order
        with DatasetWriter(root / name, name=name, source="photo-room", camera=CAMERA) as w:
            for j, i in enumerate(order):
                pose = dict(x=route.x_m[i], y=route.y_m[i], z=z, heading_deg=route.heading_deg[i]) if poses else {}
                w.add(views[z][i], sequence="route", index=j, t=0.1 * j, **pose)

    write("ref")
    write("same")
    write("low", z=1.2)
    write("shuffled", order=shuffled)
    write("short", order=np.arange(31))
    write("noposes", poses=False)
    (root / "empty").mkdir()
    (root / "empty" / "dataset.yaml").write_text("name: empty\n")
    (root / "empty" / "frames.csv").write_text("file,sequence,index,t,x,y,z,heading_deg,pitch_deg,roll_deg,place\n")
    return root


def _run(traversals, reference, query, out, *options):
    return run_cli("-q", "analyze", "route", traversals / reference, traversals / query, "-o", out, *options)


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_identical_traversals_are_recognised_perfectly(traversals, tmp_path):
    out = tmp_path / "out"
    r = _run(traversals, "ref", "same", out, "--tolerance-m", "0.05", "--representations", "raw,hsv",
             "--sequence-length", "5", "--top-k", "3", "--matrix", tmp_path / "scores.npy")
    assert r.exit_code == 0, r.stderr
    s = _summary(out)
    assert s["score_files"] == {"raw": "scores-raw.npy", "hsv": "scores-hsv.npy"}  # FILE-<representation>.npy
    assert s["recall_at_k"] == {"raw": [1.0, 1.0, 1.0], "hsv": [1.0, 1.0, 1.0]}
    assert s["sequence"]["recall_at_k"]["raw"] == [1.0, 1.0, 1.0]
    assert s["pr_auc"]["raw"] == 1.0 and s["f1_max"]["raw"] == 1.0
    assert s["n_queries"] == N_FRAMES and s["n_queries_without_truth"] == 0
    # every query frame is 0.1 m from its neighbours: within 0.05 m only itself, so chance is k/n
    np.testing.assert_allclose(s["chance_recall_at_k"], np.arange(1, 4) / N_FRAMES)
    assert sorted(p.name for p in out.iterdir()) == [
        "fig-recall-at-k.png", "fig-score-matrix.png", "matches.csv", "run.json", "summary.json", "table.csv",
        "table.md"]
    assert sorted(p.name for p in tmp_path.glob("scores*")) == ["scores-hsv.npy", "scores-raw.npy"]
    # scores: −SSD of the 64×36 grey vectors, computed here directly
    from famcli.features.base import make_representation

    ds = Dataset.read(traversals / "ref")
    X = make_representation("raw", size=(64, 36)).encode(np.stack([ds.read_image(i) for i in range(len(ds))]))
    X = X.astype(np.float64)
    expected = -((X[:, None, :] - X[None, :, :]) ** 2).sum(axis=2)
    scores = np.load(tmp_path / "scores-raw.npy")
    assert scores.dtype == np.float32 and scores.shape == (N_FRAMES, N_FRAMES)
    np.testing.assert_allclose(scores, expected, rtol=1e-4, atol=1e-3)
    run = json.loads((out / "run.json").read_text())
    assert run["parameters"]["ground_truth"] == {"by": "pose", "tolerance_m": 0.05}
    assert set(run["inputs"]) == {"reference", "query"}


def test_shuffled_query_by_order_is_at_chance(traversals, tmp_path):
    out = tmp_path / "out"
    r = _run(traversals, "ref", "shuffled", out, "--tolerance-frames", "0", "--representations", "raw")
    assert r.exit_code == 0, r.stderr
    s = _summary(out)
    chance = np.arange(1, 11) / N_FRAMES  # one true frame per query
    np.testing.assert_allclose(s["chance_recall_at_k"], chance)
    # each shuffled frame is found exactly (its own view), so recall@1 counts the permutation's fixed points
    perm = np.random.default_rng(0).permutation(N_FRAMES)
    assert s["recall_at_k"]["raw"][0] == pytest.approx(np.mean(perm == np.arange(N_FRAMES)))
    # 41 queries: the binomial s.d. of recall@10 around 10/41 is 0.067
    assert abs(s["recall_at_k"]["raw"][9] - chance[9]) < 0.2


def test_a_lower_camera_lies_between_chance_and_perfect(traversals, tmp_path):
    out = tmp_path / "out"
    r = _run(traversals, "ref", "low", out, "--tolerance-m", "0.15", "--representations", "raw", "--top-k", "5")
    assert r.exit_code == 0, r.stderr
    s = _summary(out)
    recall, chance = np.array(s["recall_at_k"]["raw"]), np.array(s["chance_recall_at_k"])
    assert chance[0] + 0.2 < recall[0] < 0.95
    assert (np.diff(recall) >= 0).all() and recall[-1] > recall[0]
    table = (out / "table.csv").read_text().splitlines()
    assert table[0] == "representation,matching,n_queries,recall_at_1,recall_at_2,recall_at_3,recall_at_4,recall_at_5," \
                       "pr_auc,f1_max"
    assert table[1].startswith(f"raw,single,{N_FRAMES},{float(recall[0])!r}")


def test_queries_beyond_the_reference_are_left_out_of_recall(traversals, tmp_path):
    out = tmp_path / "out"
    r = run_cli("analyze", "route", traversals / "short", traversals / "same", "-o", out, "--tolerance-m", "0.05",
                "--representations", "raw", "--top-k", "2")
    assert r.exit_code == 0, r.stderr
    assert "10 of 41 query frames have no reference frame within the tolerance" in r.stderr
    s = _summary(out)
    assert (s["n_queries"], s["n_queries_total"], s["n_queries_without_truth"], s["n_reference"]) == (31, 41, 10, 31)
    assert s["recall_at_k"]["raw"] == [1.0, 1.0]
    # the 31 exact matches (familiarity 0) are accepted before any of the 10 false ones
    assert s["pr_auc"]["raw"] == 1.0 and s["f1_max"]["raw"] == 1.0
    import pandas as pd

    m = pd.read_csv(out / "matches.csv")
    assert list(m.columns) == ["query", "file", "true_reference_frames", "raw_match", "raw_match_file", "raw_score",
                               "raw_correct", "raw_best_true_score", "raw_best_false_score"]
    # the best score at a true frame is the match (the frame itself); a query with none has no such score
    np.testing.assert_array_equal(m["raw_best_true_score"][:31], m["raw_score"][:31])
    assert m["raw_best_true_score"][31:].isna().all()
    # the best false score is the best match of a query with no true frame, and below the true one elsewhere
    np.testing.assert_array_equal(m["raw_best_false_score"][31:], m["raw_score"][31:])
    assert (m["raw_best_false_score"][:31] < m["raw_best_true_score"][:31]).all()
    assert m["true_reference_frames"].tolist() == [1] * 31 + [0] * 10
    assert m["raw_match"][:31].tolist() == list(range(31)) and m["raw_correct"][:31].all()
    assert not m["raw_correct"][31:].any()
    assert np.abs(m["raw_score"][:31]).max() < 1e-4  # −SSD of a frame to itself (float32 products)
    assert m["raw_score"][31:].max() < -1.0


def test_infomax_one_network_per_reference_frame(traversals, tmp_path):
    out = tmp_path / "out"
    r = _run(traversals, "ref", "same", out, "--tolerance-frames", "1", "--representations", "raw", "--memory",
             "infomax", "--raw-size", "16x12", "--top-k", "3")
    assert r.exit_code == 0, r.stderr
    s = _summary(out)
    assert s["memory"] == "infomax"
    recall = s["recall_at_k"]["raw"]
    assert recall[0] > 0.7 and recall[2] > 0.9  # far above chance (≈ 3/41 at k = 1)


@pytest.mark.parametrize("query, options, message", [
    ("noposes", ["--tolerance-m", "1"], "--tolerance-m: ground truth by pose needs x and y for every frame"),
    ("same", [], "give one of --tolerance-m D"),
    ("same", ["--tolerance-m", "1", "--tolerance-frames", "1"], "give one of --tolerance-m D"),
    ("empty", ["--tolerance-frames", "1"], "has no frames"),
    ("same", ["--tolerance-frames", "1", "--textons", "junk.npz", "--representations", "textons"], "junk.npz"),
    ("same", ["--tolerance-frames", "1", "--representations", "raw,pixels"], "unknown representation 'pixels'"),
    ("same", ["--tolerance-frames", "1", "--speeds", "1,x", "--sequence-length", "3"], "relative speeds"),
    ("same", ["--tolerance-frames", "-1"], "--tolerance-frames"),
])
def test_bad_input_is_one_error_line(traversals, tmp_path, query, options, message):
    out = tmp_path / "out"
    (traversals / "junk.npz").write_bytes(b"not a dictionary")
    options = [str(traversals / o) if o == "junk.npz" else o for o in options]
    r = _run(traversals, "ref", query, out, "--representations", "raw", *options)
    assert r.exit_code != 0
    lines = [line for line in r.stderr.splitlines() if line.startswith("Error:")]
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_existing_output_is_kept_without_overwrite(traversals, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = _run(traversals, "ref", "same", out, "--tolerance-frames", "0", "--representations", "raw")
    assert r.exit_code == 1 and r.stderr.startswith("Error:")
    assert (out / "keep.txt").read_text() == "mine"


# -- famcli score --top-k / --matrix: the same matrix, for your own recall curves --------------------

@pytest.fixture(scope="module")
def route_memory(traversals) -> Path:
    path = traversals / "ref-raw.npz"
    r = run_cli("-q", "build-memory", traversals / "ref", "-o", path, "--representation", "raw", "--raw-size", "32x18")
    assert r.exit_code == 0, r.stderr
    return path


def test_score_top_k_and_matrix(traversals, route_memory, tmp_path):
    import pandas as pd

    from famcli.features.base import make_representation

    r = run_cli("-q", "score", route_memory, traversals / "shuffled", "-o", tmp_path / "s.csv", "--top-k", "3",
                "--matrix", tmp_path / "m.npy")
    assert r.exit_code == 0, r.stderr
    rep = make_representation("raw", size=(32, 18))

    def vectors(name):
        ds = Dataset.read(traversals / name)
        return rep.encode(np.stack([ds.read_image(i) for i in range(len(ds))])).astype(np.float64)

    R, Q = vectors("ref"), vectors("shuffled")
    expected = -((Q[:, None, :] - R[None, :, :]) ** 2).sum(axis=2)
    matrix = np.load(tmp_path / "m.npy")
    assert matrix.dtype == np.float32 and matrix.shape == (N_FRAMES, N_FRAMES)
    np.testing.assert_allclose(matrix, expected, rtol=1e-4, atol=1e-3)
    table = pd.read_csv(tmp_path / "s.csv")
    order = np.argsort(-expected, axis=1, kind="stable")[:, :3]
    for j in range(3):
        assert table[f"match_{j + 1}_stored"].tolist() == order[:, j].tolist()
        np.testing.assert_allclose(table[f"match_{j + 1}_familiarity"], expected[np.arange(N_FRAMES), order[:, j]],
                                   rtol=1e-9, atol=1e-9)
    perm = np.random.default_rng(0).permutation(N_FRAMES)
    assert table["match_1_stored"].tolist() == perm.tolist()  # each shuffled frame is its own reference view
    assert table["match_1_file"].tolist() == [f"frames/route_{i:06d}.png" for i in perm]
    assert table["match_1_index"].tolist() == perm.tolist()
    assert (table["match_1_stored"] == table["nearest_stored"]).all()


@pytest.mark.parametrize("options, message", [
    (["--rotations", "--top-k", "2"], "do not combine with --rotations"),
    (["--matrix", "m.txt"], "must end in .npy"),
])
def test_score_top_k_bad_input(traversals, route_memory, tmp_path, options, message):
    r = run_cli("score", route_memory, traversals / "same", "-o", tmp_path / "s.csv",
                *[str(tmp_path / o) if o.endswith(".txt") else o for o in options])
    assert r.exit_code == 1 and r.stderr.splitlines()[-1].startswith("Error:") and message in r.stderr
    assert not (tmp_path / "s.csv").exists()


def test_score_top_k_needs_a_perfect_memory(traversals, tmp_path):
    memory = tmp_path / "im.npz"
    assert run_cli("-q", "build-memory", traversals / "ref", "-o", memory, "--representation", "raw",
                   "--memory", "infomax", "--infomax-epochs", "2").exit_code == 0
    r = run_cli("score", memory, traversals / "same", "-o", tmp_path / "s.csv", "--top-k", "2")
    assert r.exit_code == 1 and "need a perfect memory" in r.stderr.splitlines()[-1]
    assert not (tmp_path / "s.csv").exists()


def test_route_evaluation_to_frame_equals_table_csv(traversals, tmp_path):
    """Issue 16, item 8: the library's RouteEvaluation as a DataFrame is the table.csv the CLI writes; on the
    shifted-down camera (low) its numbers are the matches.csv the same run wrote, counted here."""
    import pandas as pd

    from famcli.analysis import build_models
    from famcli.analysis.route import evaluate_route, route_ground_truth

    out = tmp_path / "out"
    r = _run(traversals, "ref", "low", out, "--tolerance-m", "0.25", "--representations", "raw", "--top-k", "3",
             "--sequence-length", "5")
    assert r.exit_code == 0, r.stderr
    ref_ds, low = Dataset.read(traversals / "ref"), Dataset.read(traversals / "low")
    models, _ = build_models(["raw"], ref_ds)
    truth = route_ground_truth(ref_ds, low, tolerance_m=0.25)
    frame = evaluate_route(ref_ds, low, models, truth, top_k=3, sequence_length=5, progress=False).to_frame()
    written = pd.read_csv(out / "table.csv", keep_default_na=False, na_values=[""])
    written["matching"] = written["matching"].fillna("")
    pd.testing.assert_frame_equal(frame, written, check_dtype=False, rtol=1e-9)
    assert list(frame.columns) == ["representation", "matching", "n_queries", "recall_at_1", "recall_at_2",
                                   "recall_at_3", "pr_auc", "f1_max"]
    assert frame["matching"].tolist() == ["single", "sequences of 5", ""]
    # recall@1 by hand from the run's own matches: the share of queries whose best match is a true one
    matches = pd.read_csv(out / "matches.csv")
    assert frame.loc[0, "recall_at_1"] == pytest.approx(matches["raw_correct"].mean())
    assert frame.loc[1, "recall_at_1"] == pytest.approx(matches["raw_sequence_correct"].mean())
    assert frame.loc[2, "representation"] == "random ranking" and np.isnan(frame.loc[2, "pr_auc"])
