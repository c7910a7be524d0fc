"""Route recognition in blocks of queries (issue 30): the same results as the whole score matrix, in bounded memory.

The references are the whole-matrix functions of famcli.analysis.route and .sequences (float64, one
matrix), themselves checked against hand-worked cases and loops in test_analysis_route.py.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from conftest import assert_user_error, run_cli
from famcli.analysis.route import (ground_truth_by_order, ground_truth_by_pose, precision_recall, rank_references,
                                   route_metrics, score_matrix, sequence_match_scores)
from famcli.analysis.route_blocks import (QueryScorer, ScoreThumbnail, SequenceSearch, SparseTruth, _Sink,
                                          reduce_queries, top_k_rows)
from famcli.analysis.route_run import query_ranges
from famcli.analysis.seqslam32 import contrast_normalise32, line_search32
from famcli.analysis.sequences import local_contrast_normalise, sequence_scores
from famcli.memory.infomax import Infomax
from famcli.memory.perfect import PerfectMemory


@pytest.mark.parametrize("k", [1, 3, 11, 12, 15])
def test_top_k_rows_is_a_stable_sort_prefix_with_many_ties(k):
    S = np.random.default_rng(0).integers(0, 4, size=(50, 12)).astype(np.float32)  # ties everywhere
    index, value = top_k_rows(S, k)
    expected = rank_references(S)[:, : min(k, 12)]
    np.testing.assert_array_equal(index, expected)
    np.testing.assert_array_equal(value, np.take_along_axis(S, expected, axis=1))


def test_sparse_truth_by_pose_equals_the_dense_test_at_the_boundary():
    # a 0.1 m grid and a tolerance of exactly 0.1 and 0.3: pairs at the tolerance decided by one formula
    g = np.arange(0, 1.0, 0.1)
    R = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    Q = R[::3] + np.random.default_rng(1).normal(0, 1e-3, size=R[::3].shape) * (np.arange(len(R[::3])) % 2)[:, None]
    for tol in (0.0, 0.1, 0.3, 5.0):
        truth = SparseTruth.by_pose(Q, R, tol)
        np.testing.assert_array_equal(truth.dense(), ground_truth_by_pose(Q, R, tol))
    assert SparseTruth.by_pose(Q, R, 0.1).counts().max() == 5  # a grid point and its four neighbours


@pytest.mark.parametrize("shape,tol", [((20, 20), 0), ((20, 13), 2), ((5, 30), 40)])
def test_sparse_truth_by_order_and_from_dense(shape, tol):
    dense = ground_truth_by_order(*shape, tol)
    truth = SparseTruth.by_order(*shape, tol)
    np.testing.assert_array_equal(truth.dense(), dense)
    np.testing.assert_array_equal(truth.rows(3, 5), dense[3:5])
    again = SparseTruth.from_dense(dense)
    np.testing.assert_array_equal(again.indptr, truth.indptr)
    np.testing.assert_array_equal(again.indices, truth.indices)


def test_contrast_normalise32_equals_the_reference_with_flat_windows():
    rng = np.random.default_rng(2)
    S = (rng.normal(size=(30, 80)) * 10 - 500).astype(np.float32)
    S[3, 10:40] = -7.0  # flat windows inside a row, and one flat row
    S[4] = -3.0
    for radius in (1, 5, 50):
        reference = local_contrast_normalise(0.0 - S.astype(np.float64), radius)
        mine = contrast_normalise32(S, radius)
        assert mine.dtype == np.float32
        np.testing.assert_allclose(mine, reference, rtol=1e-6, atol=1e-6)
        assert (mine[4] == 0).all()
        if 10 + radius < 40 - radius:  # windows wholly inside the flat run
            assert (mine[3, 10 + radius : 40 - radius] == 0).all()


@pytest.mark.parametrize("speeds,length", [((0.8, 0.9, 1.0, 1.1, 1.2), 10), ((-1.0, 1.0, 2.5), 4), ((1.0,), 60)])
def test_line_search32_equals_the_reference_and_any_band(speeds, length):
    D = np.random.default_rng(3).normal(size=(40, 70))
    reference, which_ref = sequence_scores(D, length, speeds)
    mine, which = line_search32(D.astype(np.float32), 0, 40, length, speeds)
    np.testing.assert_allclose(mine, reference, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(which, which_ref)
    # the rows of queries 25 … 39 from a band that starts L − 1 rows before them: the same bytes
    a = max(0, 25 - (length - 1))
    band, band_which = line_search32(D[a:].astype(np.float32), a, 15, length, speeds)
    np.testing.assert_array_equal(band, mine[25:])
    np.testing.assert_array_equal(band_which, which[25:])


def test_line_search32_refuses_a_band_too_short():
    with pytest.raises(ValueError, match="fewer than L"):
        line_search32(np.zeros((5, 9), np.float32), 10, 3, 4, (1.0,))


def _traversals(n_ref=90, n_q=70, d=24, seed=4):
    """A reference route and a noisy query along it (query q near reference 1.2 q), float32 vectors."""
    rng = np.random.default_rng(seed)
    R = np.cumsum(rng.normal(size=(n_ref, d)), axis=0).astype(np.float32)
    pos = np.minimum((np.arange(n_q) * 1.2).round().astype(int), n_ref - 1)
    Q = (R[pos] + rng.normal(0, 2.0, size=(n_q, d))).astype(np.float32)
    truth = np.abs(np.arange(n_ref)[None, :] - pos[:, None]) <= 2
    truth[-3:] = False  # three queries with no true frame
    return R, Q, truth


@pytest.mark.parametrize("memory", [PerfectMemory, lambda: Infomax(n_novelty=6, epochs=3, random_state=0)],
                         ids=["perfect", "infomax"])
def test_blocks_equal_the_whole_matrix(memory):
    R, Q, truth = _traversals()
    S = score_matrix(memory, R, Q)
    sparse = SparseTruth.from_dense(truth)
    scorer = QueryScorer(memory, R, Q)
    search = SequenceSearch(8, (0.8, 1.0, 1.2, 1.4), 5)
    runs = [reduce_queries(scorer, sparse, 0, len(Q), 10, search, block_rows=b) for b in (1, 7, 256)]
    for single, sequence in runs[:2]:  # other block sizes: BLAS's last bits differ, the matches do not
        for got, want in ((single, runs[2][0]), (sequence, runs[2][1])):
            for name in ("top_index", "first_hit"):
                np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
            for name in ("top_score", "best_true", "best_false"):
                np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-5)
    # one block of every query is the whole matrix's product: exactly the whole matrix's numbers
    single, sequence = runs[2]
    # single frames: the whole matrix's ranking, recall@k, matches and PR curve
    np.testing.assert_array_equal(single.top_index, rank_references(S)[:, :10])
    metrics = route_metrics(S, truth, 10)
    has = truth.any(axis=1)
    recall = [(single.first_hit[has] < k).mean() for k in range(1, 11)]
    np.testing.assert_array_equal(recall, metrics.recall_at_k)
    np.testing.assert_array_equal(single.top_score[:, 0], metrics.confidence)
    np.testing.assert_array_equal(single.best_true[has], np.where(truth, S, -np.inf).max(axis=1)[has])
    np.testing.assert_array_equal(single.best_false, np.where(truth, -np.inf, S).max(axis=1))
    assert np.isnan(single.best_true[~has]).all()
    # sequences: the float64 reference on the whole matrix gives the same matches and recall
    seq, which = sequence_match_scores(S, 8, search.speeds, 5)
    seq_metrics = route_metrics(seq, truth, 10)
    np.testing.assert_array_equal(sequence.top_index[:, 0], seq_metrics.match)
    np.testing.assert_allclose(sequence.top_score[:, 0], seq_metrics.confidence, rtol=1e-5)
    np.testing.assert_array_equal([(sequence.first_hit[has] < k).mean() for k in range(1, 11)],
                                  seq_metrics.recall_at_k)
    np.testing.assert_array_equal(sequence.speed_index, which[np.arange(len(Q)), seq_metrics.match])
    pr = precision_recall(S, truth)
    from famcli.analysis.route import metrics_from_reduction

    mine = metrics_from_reduction(single, has, 10).precision_recall
    np.testing.assert_array_equal(mine.precision, pr.precision)
    assert mine.auc == pr.auc and mine.f1_max == pr.f1_max


def test_ranges_from_any_start_equal_one_run():
    """Ranges of whole blocks (as Dask's workers get them) recompute the band before their start: the same bytes."""
    R, Q, truth = _traversals(seed=5)
    scorer = QueryScorer(PerfectMemory, R, Q)
    sparse = SparseTruth.from_dense(truth)
    search = SequenceSearch(12, (0.9, 1.0, 1.2), 3)
    whole = reduce_queries(scorer, sparse, 0, len(Q), 5, search, block_rows=8)
    ranges = query_ranges(len(Q), 8, 4)
    assert ranges[0][0] == 0 and ranges[-1][1] == len(Q) and all(a % 8 == 0 for a, _ in ranges)
    parts = [reduce_queries(scorer, sparse, a, b, 5, search, block_rows=8) for a, b in ranges]
    for j in (0, 1):
        np.testing.assert_array_equal(np.concatenate([p[j].top_index for p in parts]), whole[j].top_index)
        np.testing.assert_array_equal(np.concatenate([p[j].top_score for p in parts]), whole[j].top_score)


def test_matrix_and_thumbnail_sinks():
    R, Q, truth = _traversals(n_ref=50, n_q=45, seed=6)
    scorer = QueryScorer(PerfectMemory, R, Q)
    matrix = np.zeros((45, 50), np.float32)
    sink = _Sink(matrix=matrix, thumbnail=ScoreThumbnail(45, 50, cells=10))
    reduce_queries(scorer, SparseTruth.from_dense(truth), 0, 45, 3, None, block_rows=4, sink=sink)
    # the matrix is the blocks' scores; and those are −SSD, here in float64 directly
    S = np.concatenate([scorer.rows(a, min(45, a + 4)) for a in range(0, 45, 4)])
    np.testing.assert_array_equal(matrix, S)
    direct = -((Q[:, None, :].astype(np.float64) - R[None, :, :]) ** 2).sum(axis=2)
    np.testing.assert_allclose(matrix, direct, rtol=1e-5, atol=1e-3)
    # bins of 5 × 5 frames: each the mean of its rows scaled to 0 … 1
    S = S.astype(np.float64)
    scaled = (S - S.min(axis=1, keepdims=True)) / np.ptp(S, axis=1, keepdims=True)
    expected = scaled.reshape(9, 5, 10, 5).mean(axis=(1, 3))
    np.testing.assert_allclose(sink.thumbnail.image(), expected, rtol=1e-12)
    np.testing.assert_array_equal(sink.thumbnail.truth(SparseTruth.from_dense(truth)),
                                  truth.reshape(9, 5, 10, 5).any(axis=(1, 3)))


def test_peak_memory_follows_the_block_not_the_matrix():
    n = 1500
    rng = np.random.default_rng(7)
    R = rng.normal(size=(n, 16)).astype(np.float32)
    Q = (R + rng.normal(0, 0.1, size=R.shape)).astype(np.float32)
    scorer = QueryScorer(PerfectMemory, R, Q)
    truth = SparseTruth.by_order(n, n, 1)
    search = SequenceSearch(10, (0.9, 1.0, 1.1), 5)
    tracemalloc.start()
    try:
        single, _ = reduce_queries(scorer, truth, 0, n, 5, search, block_rows=16)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    matrix_bytes = n * n * 4  # 9 MB: the float32 matrix alone
    assert peak < 0.5 * matrix_bytes, peak
    assert (single.first_hit == 0).mean() > 0.95  # and it still recognises the route


def test_cli_any_memory_limit_gives_the_same_files(tmp_path):
    """Blocks of a few rows (a 1 MB limit) and of every row write the same tables and matches."""
    _small_traversals(tmp_path, n=600, seed=8)
    runs = {}
    for label, extra in (("small", ["--memory-limit", "0.05MB"]), ("tiny", ["--memory-limit", "1MB"]),
                         ("default", [])):
        out = tmp_path / label
        r = run_cli("--quiet", "analyze", "route", tmp_path / "ref", tmp_path / "qry", "-o", out, "--tolerance-m",
                    "0.15", "--representations", "raw", "--raw-size", "8x6", "--sequence-length", "5",
                    "--no-figures", *extra)
        runs[label] = (r, out)
    assert_user_error(runs["small"][0], "memory-limit", "less than 1 MB")
    for label in ("tiny", "default"):
        assert runs[label][0].exit_code == 0, runs[label][0].stderr
        assert not list(runs[label][1].glob("fig-*"))
    import json

    blocks = {l: json.loads((runs[l][1] / "run.json").read_text())["parameters"]["block_rows"] for l in ("tiny", "default")}
    # 1 MB: 0.2 MB of vectors and memory, then 80 bytes a score: about 17 rows of 600 scores
    assert blocks["default"] == 256 and 5 < blocks["tiny"] < 30, blocks
    import pandas as pd

    tiny, default = (pd.read_csv(runs[l][1] / "table.csv") for l in ("tiny", "default"))
    pd.testing.assert_frame_equal(tiny, default, rtol=1e-6)
    tiny, default = (pd.read_csv(runs[l][1] / "matches.csv") for l in ("tiny", "default"))
    assert list(tiny.columns) == list(default.columns)
    for column in tiny.columns:  # the same matches; the scores to BLAS's last bits (blocks of ~17 and 256 rows)
        if column.endswith("score") and "sequence" in column:
            # z-scores: a score's last bits (1e-7 of an SSD of ~1e5) over a local s.d. of ~1e2
            np.testing.assert_allclose(tiny[column], default[column], rtol=0, atol=1e-3)
        elif column.endswith("score"):  # −SSD as ‖q‖² + ‖r‖² − 2q·r: a small SSD keeps fewer of float32's digits
            np.testing.assert_allclose(tiny[column], default[column], rtol=1e-4)
        else:
            assert tiny[column].tolist() == default[column].tolist(), column


def test_memory_limit_below_one_row_is_one_error_line(tmp_path):
    from famcli.camera import Camera
    from famcli.dataset import DatasetWriter

    rng = np.random.default_rng(9)
    for name in ("ref", "qry"):
        with DatasetWriter(tmp_path / name, camera=Camera(320, 240, 90.0)) as w:
            for k in range(8):
                w.add(rng.integers(0, 256, (240, 320, 3), dtype=np.uint8), sequence="r", x=float(k), y=0.0)
    out = tmp_path / "out"
    r = run_cli("analyze", "route", tmp_path / "ref", tmp_path / "qry", "-o", out, "--tolerance-frames", "0",
                "--representations", "raw", "--raw-size", "320x240", "--memory-limit", "1MB")
    assert_user_error(r, "memory limit of 1.0 MB", "raise the memory limit")
    assert not out.exists() and not list(tmp_path.glob(".*tmp*"))
    r = run_cli("analyze", "route", tmp_path / "ref", tmp_path / "qry", "-o", out, "--tolerance-frames", "0",
                "--matrix", tmp_path / "m.npy", "--scheduler", "tcp://127.0.0.1:1")
    assert_user_error(r, "--matrix", "--scheduler")
    r = run_cli("analyze", "route", tmp_path / "ref", tmp_path / "qry", "-o", out, "--tolerance-frames", "0",
                "--memory-limit", "lots")
    assert_user_error(r, "not an amount of memory")


def test_dask_cluster_gives_the_local_bytes(tmp_path):
    """Issue 30: ``--scheduler`` on a real LocalCluster of 2 workers writes the local run's tables and matches."""
    distributed = pytest.importorskip("distributed")
    n = 300
    _small_traversals(tmp_path, n=n, noise=25.0, seed=10)
    # 2 MB: blocks of some 60 rows, so each of the 2 workers scores several ranges of whole blocks
    common = ["analyze", "route", tmp_path / "ref", tmp_path / "qry", "--tolerance-m", "0.15", "--representations",
              "raw,hsv", "--raw-size", "8x6", "--sequence-length", "6", "--memory-limit", "2MB", "--top-k", "4"]
    local = run_cli("--quiet", *common, "-o", tmp_path / "local")
    assert local.exit_code == 0, local.stderr
    # threads, not processes (as test_sweep): tasks and results still cross TCP, pickled
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=False,
                                  protocol="tcp", dashboard_address=None) as cluster:
        remote = run_cli("--quiet", *common, "-o", tmp_path / "dask", "--scheduler", cluster.scheduler_address)
        assert remote.exit_code == 0, remote.stderr
    import json

    block_rows = json.loads((tmp_path / "dask" / "run.json").read_text())["parameters"]["block_rows"]
    assert 10 < block_rows < n // 2, block_rows  # two ranges at least: both workers score
    for name in ("table.csv", "table.md", "matches.csv"):
        assert (tmp_path / "dask" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
    assert json.loads((tmp_path / "dask" / "summary.json").read_text()) == \
        json.loads((tmp_path / "local" / "summary.json").read_text())


def test_per_frame_memories_above_the_limit_are_refused_after_one_fit():
    from famcli.infra.errors import InputError

    R, Q, _ = _traversals(n_ref=200, n_q=10, d=64, seed=11)
    made = []

    def infomax():
        made.append(1)
        return Infomax(n_novelty=64, epochs=1, random_state=0)

    # each network holds a 64 × 64 float weight matrix (and its state): 200 of them are more than 1 MB
    with pytest.raises(InputError, match="200 memories of .* above the memory limit of 1.0 MB"):
        QueryScorer(infomax, R, Q, memory_limit_bytes=1_000_000)
    assert len(made) == 2  # the check's memory and the first frame's: no more fitted before the refusal
    scorer = QueryScorer(infomax, R, Q, memory_limit_bytes=10**9)
    assert len(scorer.per_frame) == 200


def _small_traversals(tmp_path, n=40, noise=20.0, seed=12):
    """Two traversals of n random 8×6 frames 0.1 m apart: "ref", and "qry" the same frames with Gaussian noise."""
    from famcli.camera import Camera
    from famcli.dataset import DatasetWriter

    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (n, 6, 8, 3)).astype(np.float64)
    for name, sd in (("ref", 0.0), ("qry", noise)):
        with DatasetWriter(tmp_path / name, camera=Camera(8, 6, 90.0)) as w:
            for k in range(n):
                w.add(np.clip(base[k] + rng.normal(0, sd, base[k].shape), 0, 255).astype(np.uint8), sequence="r",
                      x=0.1 * k, y=0.0)
    return tmp_path / "ref", tmp_path / "qry"


def test_encoding_cache_skips_the_second_encoding(tmp_path, monkeypatch):
    """Issue 30, part 2: a second run with another memory and tolerance takes the vectors from the cache."""
    import famcli.frames

    ref, qry = _small_traversals(tmp_path)
    cache = tmp_path / "cache"
    args = ["--quiet", "analyze", "route", ref, qry, "--representations", "raw,hsv", "--raw-size", "8x6",
            "--no-figures", "--cache", cache]
    first = run_cli(*args, "-o", tmp_path / "a", "--tolerance-m", "0.15")
    assert first.exit_code == 0, first.stderr
    assert len(list((cache / "vectors").glob("*.npy"))) == 4  # two datasets × two representations

    def no_encoding(*a, **k):
        raise AssertionError("encoded again")

    monkeypatch.setattr(famcli.frames, "encode_frames", no_encoding)
    second = run_cli(*args, "-o", tmp_path / "b", "--tolerance-frames", "1", "--memory", "infomax")
    assert second.exit_code == 0, second.stderr
    import json

    run = json.loads((tmp_path / "b" / "run.json").read_text())
    assert run["parameters"]["cache"]["used"] == {"reference": ["raw", "hsv"], "query": ["raw", "hsv"]}
    # a run without the cache gives the same numbers as the one from it
    monkeypatch.undo()
    plain = run_cli("--quiet", "analyze", "route", ref, qry, "--representations", "raw,hsv", "--raw-size", "8x6",
                    "--no-figures", "-o", tmp_path / "c", "--tolerance-frames", "1", "--memory", "infomax")
    assert plain.exit_code == 0, plain.stderr
    assert (tmp_path / "b" / "table.csv").read_bytes() == (tmp_path / "c" / "table.csv").read_bytes()


def test_encoding_cache_key_follows_the_content_and_the_encoding(tmp_path):
    from famcli.dataset import Dataset
    from famcli.encoding_cache import dataset_digest, encode_cached
    from famcli.model import ModelSpec, build_model

    ref, _ = _small_traversals(tmp_path)
    ds = Dataset.read(ref)
    models = {"raw": build_model(ModelSpec("raw", "perfect", representation_params={"size": (8, 6)}))}
    vectors, cached = encode_cached(ds, models, tmp_path / "cache")
    assert cached == []
    again, cached = encode_cached(ds, models, tmp_path / "cache")
    assert cached == ["raw"] and np.array_equal(again["raw"], vectors["raw"])
    other = {"raw": build_model(ModelSpec("raw", "perfect", representation_params={"size": (4, 3)}))}
    assert encode_cached(ds, other, tmp_path / "cache")[1] == []  # another size: another entry
    # a frame rewritten with other pixels (its size kept) is another dataset
    before = dataset_digest(ds)
    frame = ref / ds.frames["file"].iat[3]
    data = bytearray(frame.read_bytes())
    import cv2

    img = cv2.imread(str(frame))
    cv2.imwrite(str(frame), 255 - img)
    assert dataset_digest(Dataset.read(ref)) != before
    fresh, cached = encode_cached(Dataset.read(ref), models, tmp_path / "cache")
    assert cached == [] and not np.array_equal(fresh["raw"][3], vectors["raw"][3])
    frame.write_bytes(bytes(data))
    # a damaged entry is encoded again, not read
    for entry in (tmp_path / "cache" / "vectors").glob("*.npy"):
        entry.write_bytes(b"not an array")
    assert encode_cached(Dataset.read(ref), models, tmp_path / "cache")[1] == []


def test_cache_inside_an_input_is_refused(tmp_path):
    ref, qry = _small_traversals(tmp_path, n=10)
    before = sorted(p.name for p in ref.iterdir())
    r = run_cli("analyze", "route", ref, qry, "-o", tmp_path / "out", "--tolerance-frames", "0", "--cache", ref / "c")
    assert_user_error(r, "--cache", "inside REFERENCE", "write into an input")
    assert sorted(p.name for p in ref.iterdir()) == before and not (tmp_path / "out").exists()


def test_mean_absolute_difference_on_levels_and_on_floats():
    """--metric mad: −Σ|q − r| / d, exact integer sums over 255 d for raw pixels, float32 sums otherwise; any block."""
    rng = np.random.default_rng(13)
    R = (rng.integers(0, 256, (300, 40)) / 255).astype(np.float32)  # raw pixels as encoded: levels / 255
    Q = (rng.integers(0, 256, (30, 40)) / 255).astype(np.float32)
    scorer = QueryScorer(PerfectMemory, R, Q, metric="mad")
    assert scorer.levels is not None
    direct = -np.abs(Q[:, None, :].astype(np.float64) - R[None, :, :].astype(np.float64)).mean(axis=2)
    np.testing.assert_allclose(scorer.rows(0, 30), direct, rtol=1e-7, atol=0)
    np.testing.assert_array_equal(np.concatenate([scorer.rows(a, a + 7) for a in range(0, 28, 7)] + [scorer.rows(28, 30)]),
                                  scorer.rows(0, 30))
    Rf, Qf = R + np.float32(1e-3), Q  # not levels: summed in float32
    floats = QueryScorer(PerfectMemory, Rf, Qf, metric="mad")
    assert floats.levels is None
    direct = -np.abs(Qf[:, None, :].astype(np.float64) - Rf[None, :, :].astype(np.float64)).mean(axis=2)
    np.testing.assert_allclose(floats.rows(0, 30), direct, rtol=1e-5)
    from famcli.infra.errors import ParameterError

    with pytest.raises(ParameterError, match="perfect memory's score"):
        QueryScorer(lambda: Infomax(n_novelty=4, epochs=1), R, Q, metric="mad")


def test_cli_metric_mad_and_its_refusal(tmp_path):
    ref, qry = _small_traversals(tmp_path)
    out = tmp_path / "sad"
    r = run_cli("--quiet", "analyze", "route", ref, qry, "-o", out, "--tolerance-m", "0.15", "--representations", "raw",
                "--raw-size", "8x6", "--metric", "mad", "--no-figures", "--matrix", tmp_path / "mad.npy")
    assert r.exit_code == 0, r.stderr
    from famcli.dataset import Dataset
    from famcli.features.base import make_representation

    enc = make_representation("raw", size=(8, 6))
    X = [enc.encode(np.stack([d.read_image(i) for i in range(len(d))])).astype(np.float64)
         for d in (Dataset.read(ref), Dataset.read(qry))]
    direct = -np.abs(X[1][:, None, :] - X[0][None, :, :]).mean(axis=2)
    np.testing.assert_allclose(np.load(tmp_path / "mad.npy"), direct, rtol=1e-6)
    r = run_cli("analyze", "route", ref, qry, "-o", tmp_path / "no", "--tolerance-m", "0.15", "--memory", "infomax",
                "--metric", "mad")
    assert_user_error(r, "--metric mad", "--memory infomax")
    assert not (tmp_path / "no").exists()


def test_raw_clahe_is_opencvs_clahe_of_the_resized_frame():
    import cv2

    from famcli.features.base import make_representation

    rng = np.random.default_rng(14)
    # a dim, low-contrast scene: levels 100 … 130 with a gradient
    frames = (100 + 30 * np.linspace(0, 1, 96)[None, None, :, None] * rng.random((3, 48, 1, 1))
              + rng.normal(0, 2, (3, 48, 96, 3))).clip(0, 255).astype(np.uint8)
    rep = make_representation("raw", size=(32, 16), normalise="clahe")
    got = rep.encode(frames)
    for k, frame in enumerate(frames):
        grey = cv2.resize(cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY), (32, 16), interpolation=cv2.INTER_AREA)
        want = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(grey).reshape(-1) / 255
        np.testing.assert_allclose(got[k], want, rtol=0, atol=1e-7)
        assert np.ptp(got[k]) > np.ptp(grey) / 255  # the contrast is stretched
    flat = np.full((1, 48, 96, 3), 77, dtype=np.uint8)
    assert np.ptp(rep.encode(flat)) == 0  # nothing to equalise in a flat frame
    # windows share the resize and stay the crops' encoding, byte for byte
    wide = rng.integers(0, 256, (36, 200, 3), dtype=np.uint8)
    starts = np.arange(0, 200 - 64 + 1, 4)
    np.testing.assert_array_equal(rep.encode_windows(wide, starts, 64),
                                  rep.encode(np.stack([wide[:, s : s + 64] for s in starts])))


def test_clahe_is_refused_where_it_does_not_apply(tmp_path):
    from famcli.features.base import make_representation
    from famcli.infra.errors import ParameterError

    with pytest.raises(ParameterError, match="clahe equalises raw pixels"):
        make_representation("edges", size=(32, 16), normalise="clahe")
    ref, qry = _small_traversals(tmp_path, n=10)
    r = run_cli("analyze", "route", ref, qry, "-o", tmp_path / "out", "--tolerance-frames", "0",
                "--representations", "raw,edges", "--normalise", "clahe")
    assert_user_error(r, "clahe")
    ok = run_cli("--quiet", "analyze", "route", ref, qry, "-o", tmp_path / "ok", "--tolerance-frames", "0",
                 "--representations", "raw", "--raw-size", "8x6", "--normalise", "clahe", "--no-figures")
    assert ok.exit_code == 0, ok.stderr
    import json

    run = json.loads((tmp_path / "ok" / "run.json").read_text())
    assert run["parameters"]["representations"]["raw"]["normalise"] == "clahe"


def test_export_c_refuses_a_clahe_memory(tmp_path):
    ref, _ = _small_traversals(tmp_path, n=10)
    mem = tmp_path / "clahe.npz"
    r = run_cli("--quiet", "build-memory", ref, "-o", mem, "--representation", "raw", "--raw-size", "8x6",
                "--normalise", "clahe")
    assert r.exit_code == 0, r.stderr
    r = run_cli("export", "c", mem, "-o", tmp_path / "c")
    assert_user_error(r, "no CLAHE")
    assert not (tmp_path / "c").exists()
