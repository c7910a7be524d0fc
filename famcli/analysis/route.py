"""Route recognition across traversals: recall@k, precision–recall and SeqSLAM sequence matching.

Two traversals of one route — a *reference* (what the memory learned) and a
*query* (another day, season, lighting, height) — give a score matrix
``scores[q, r]``: the familiarity of query frame ``q`` to reference frame ``r``
(higher = more familiar). Everything here works on such arrays:

- ground truth as a boolean matrix ``truth[q, r]``: by pose
  (:func:`ground_truth_by_pose`, horizontal distance within a tolerance) or by
  order (:func:`ground_truth_by_order`, ``|q − r| ≤ N``);
- :func:`recall_at_k`: the fraction of queries (those with at least one true
  reference frame) whose k best-scoring reference frames include a true one;
  :func:`chance_recall_at_k` is its expectation for a random ranking;
- :func:`precision_recall`: each query's best match, with its familiarity as
  the confidence, accepted above a threshold; the curve, its area (average
  precision) and the maximum F1;
- :func:`local_contrast_normalise` and :func:`sequence_scores`: sequence
  matching after SeqSLAM (Milford & Wyeth 2012): each difference is normalised
  by the mean and standard deviation of its neighbours along the reference, then
  each query is scored against each reference frame by the best straight line of
  ``length`` query frames through the normalised matrix, over a set of relative
  speeds.

A query with no true reference frame (none within the tolerance) cannot be
recalled: it is left out of recall@k and of the recall of the PR curve, but its
best match still counts as a false positive whenever its confidence is above
the threshold — a system should reject it (Schubert, Neubert, Garg, Milford &
Fischer 2023, *Visual place recognition: a tutorial*).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from famcli.analysis.sequences import (  # re-exported: the route API as before the split
    SEQSLAM_CONTRAST_RADIUS,
    SEQSLAM_SPEEDS,
    check_score_matrix,
    local_contrast_normalise,
    sequence_match_scores,
    sequence_scores,
)
# DEFAULT_MEMORY_FRACTION, default_memory_limit_bytes and route_truth are re-exported: the route API
from famcli.analysis.route_blocks import (DEFAULT_MEMORY_FRACTION, checked_positions, default_memory_limit_bytes,
                                          route_truth)
from famcli.infra.errors import ParameterError

__all__ = [
    "ground_truth_by_pose", "ground_truth_by_order", "rank_references", "top_matches", "recall_at_k", "chance_recall_at_k",
    "best_matches", "PrecisionRecall", "precision_recall", "local_contrast_normalise", "sequence_scores",
    "SEQSLAM_SPEEDS", "SEQSLAM_CONTRAST_RADIUS", "sequence_match_scores", "score_matrix", "RouteMetrics",
    "route_metrics", "route_ground_truth", "route_truth", "RouteEvaluation", "evaluate_route", "metrics_from_reduction",
    "precision_recall_of_matches", "chance_recall_from_counts", "default_memory_limit_bytes", "DEFAULT_MEMORY_FRACTION",
    "stored_score_matrix", "stored_top_matches",
]



def _truth(truth, shape: tuple[int, int]) -> np.ndarray:
    T = np.asarray(truth, dtype=bool)
    if T.shape != shape:
        raise ParameterError("ground_truth", f"ground_truth has shape {T.shape}, the scores {shape}")
    return T


def ground_truth_by_pose(query_xy_m, reference_xy_m, tolerance_m: float) -> np.ndarray:
    """Which reference frames lie within ``tolerance_m`` of each query frame (horizontal distance).

    Parameters
    ----------
    query_xy_m : array_like (n_queries, 2)
        Query positions x, y in metres.
    reference_xy_m : array_like (n_reference, 2)
        Reference positions x, y in metres.
    tolerance_m : float
        Largest distance, metres, at which a reference frame is the same place (inclusive).

    Returns
    -------
    ndarray (n_queries, n_reference) bool
        ``truth[q, r] = ‖p_q − p_r‖ ≤ tolerance_m``. Heights are not compared: a
        traversal flown higher is the same route.
    """
    Q, R, tolerance_m = checked_positions(query_xy_m, reference_xy_m, tolerance_m)
    d2 = ((Q[:, None, :] - R[None, :, :]) ** 2).sum(axis=2)
    return d2 <= tolerance_m * tolerance_m


def ground_truth_by_order(n_queries: int, n_reference: int, tolerance_frames: int) -> np.ndarray:
    """Traversals that run in step: query frame ``q`` is reference frame ``r`` when ``|q − r| ≤ tolerance_frames``.

    Returns
    -------
    ndarray (n_queries, n_reference) bool
        Queries beyond the end of the reference by more than the tolerance have
        no true reference frame.
    """
    if int(tolerance_frames) != tolerance_frames or tolerance_frames < 0:
        raise ParameterError("tolerance_frames", f"tolerance_frames must be a whole number ≥ 0, got {tolerance_frames}")
    q = np.arange(int(n_queries))[:, None]
    r = np.arange(int(n_reference))[None, :]
    return np.abs(q - r) <= int(tolerance_frames)


def rank_references(scores) -> np.ndarray:
    """Reference frames of each query from best to worst score (ties: the lower index first).

    Returns
    -------
    ndarray (n_queries, n_reference) int64
    """
    S = check_score_matrix(scores)
    return np.argsort(-S, axis=1, kind="stable")


def top_matches(scores, top_k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``top_k`` best reference frames of each query and their scores, best first.

    Returns
    -------
    index : ndarray (n_queries, min(top_k, n_reference)) int64
        Ties rank the lower reference index first (:func:`rank_references`).
    score : ndarray (n_queries, min(top_k, n_reference)) float64
    """
    S = check_score_matrix(scores)
    if int(top_k) != top_k or top_k < 1:
        raise ParameterError("top_k", f"top_k must be a whole number ≥ 1, got {top_k}")
    index = rank_references(S)[:, : int(top_k)]
    return index, np.take_along_axis(S, index, axis=1)


def recall_at_k(scores, ground_truth, top_k: int) -> np.ndarray:
    """recall@k for k = 1 … ``top_k``: share of queries with a true frame among their k best references.

    Parameters
    ----------
    scores : array_like (n_queries, n_reference)
        Familiarity, higher = more familiar.
    ground_truth : array_like (n_queries, n_reference) bool
        True reference frames of each query.
    top_k : int
        Largest k (capped at the number of reference frames: beyond it recall
        stays at its value for k = n_reference).

    Returns
    -------
    ndarray (top_k,) float64
        ``recall[k − 1]``, over the queries that have at least one true
        reference frame; NaN when no query has one. Ties rank the lower
        reference index first (:func:`rank_references`).
    """
    S = check_score_matrix(scores)
    T = _truth(ground_truth, S.shape)
    if int(top_k) != top_k or top_k < 1:
        raise ParameterError("top_k", f"top_k must be a whole number ≥ 1, got {top_k}")
    top_k = int(top_k)
    has_truth = T.any(axis=1)
    if not has_truth.any():
        return np.full(top_k, np.nan)
    order = rank_references(S[has_truth])
    hits = np.take_along_axis(T[has_truth], order, axis=1)
    first_hit = hits.argmax(axis=1)  # rank (0-based) of the best-ranked true frame; each row has one
    k = np.arange(1, top_k + 1)
    return (first_hit[None, :] < k[:, None]).mean(axis=1)


def chance_recall_at_k(ground_truth, top_k: int) -> np.ndarray:
    """Expected recall@k of a ranking drawn uniformly at random (the floor a memory must beat).

    A query with g true frames among n misses all of them in k random picks with
    probability C(n − g, k) / C(n, k) = ∏_{i<k} (n − g − i) / (n − i); with
    g = 1 the chance of a hit is k / n.

    Returns
    -------
    ndarray (top_k,) float64
        Mean over the queries with at least one true frame (NaN when none has one).
    """
    T = np.asarray(ground_truth, dtype=bool)
    if T.ndim != 2:
        raise ParameterError("ground_truth", f"ground_truth must be a (queries, reference) matrix, got {T.shape}")
    return chance_recall_from_counts(T.sum(axis=1), T.shape[1], top_k)


def chance_recall_from_counts(counts, n_reference: int, top_k: int) -> np.ndarray:
    """:func:`chance_recall_at_k` from each query's number of true reference frames (of ``n_reference``)."""
    if int(top_k) != top_k or top_k < 1:
        raise ParameterError("top_k", f"top_k must be a whole number ≥ 1, got {top_k}")
    n = int(n_reference)
    g = np.asarray(counts)
    g = g[g > 0].astype(np.float64)
    if len(g) == 0:
        return np.full(int(top_k), np.nan)
    out = np.empty(int(top_k))
    miss = np.ones_like(g)
    for k in range(int(top_k)):
        if k < n:
            miss *= np.clip(n - g - k, 0, None) / (n - k)
        out[k] = 1.0 - miss.mean()
    return out


def best_matches(scores) -> tuple[np.ndarray, np.ndarray]:
    """Each query's best reference frame and its score (the confidence of the match).

    Returns
    -------
    index : ndarray (n_queries,) int64
        Best-scoring reference frame (the lowest index on ties).
    confidence : ndarray (n_queries,) float64
        Its score.
    """
    S = check_score_matrix(scores)
    index = S.argmax(axis=1)
    return index, S[np.arange(len(S)), index]


@dataclass(frozen=True)
class PrecisionRecall:
    """A precision–recall curve of best matches, one point per distinct confidence threshold.

    Attributes
    ----------
    threshold : ndarray (n,)
        Confidences, descending; point i accepts every match with confidence ≥ threshold[i].
    precision, recall : ndarray (n,)
        At each threshold: precision = TP / accepted; recall = TP / (queries with a true frame).
    auc : float
        Area under the curve as average precision, Σ (R_i − R_{i−1}) P_i with R_0 = 0 (no
        interpolation; scikit-learn's ``average_precision_score`` when every query has a true frame).
    f1_max : float
        Largest 2PR / (P + R) over the thresholds (0 when no match is right).
    n_positive : int
        Queries with a true reference frame (recall's denominator).
    """

    threshold: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    auc: float
    f1_max: float
    n_positive: int


def precision_recall(scores, ground_truth) -> PrecisionRecall:
    """Precision–recall of single best matches, with the best-match score as confidence.

    Each query is matched to its best reference frame (:func:`best_matches`);
    the match is right when that frame is true for the query. Lowering the
    threshold accepts matches in order of decreasing confidence (tied
    confidences together). A query without a true frame can only add false
    positives.

    Returns
    -------
    PrecisionRecall
        With NaN area and F1 when no query has a true frame.
    """
    S = check_score_matrix(scores)
    T = _truth(ground_truth, S.shape)
    index, confidence = best_matches(S)
    return precision_recall_of_matches(confidence, T[np.arange(len(S)), index], int(T.any(axis=1).sum()))


def precision_recall_of_matches(confidence, correct, n_positive: int) -> PrecisionRecall:
    """Precision–recall of one match per query, from each match's confidence and whether it is right.

    Parameters
    ----------
    confidence : array_like (n_queries,) float
        The best match's score.
    correct : array_like (n_queries,) bool
        Whether it is a true reference frame.
    n_positive : int
        Queries with a true reference frame (recall's denominator).

    Returns
    -------
    PrecisionRecall
        As :func:`precision_recall`, which it computes once the matches are known.
    """
    confidence = np.asarray(confidence, dtype=np.float64)
    correct = np.asarray(correct, dtype=bool)
    order = np.argsort(-confidence, kind="stable")
    conf, hit = confidence[order], correct[order]
    tp = np.cumsum(hit)
    accepted = np.arange(1, len(hit) + 1)
    last = np.r_[np.flatnonzero(conf[1:] != conf[:-1]), len(conf) - 1]  # end of each run of ties
    tp, accepted, threshold = tp[last].astype(np.float64), accepted[last], conf[last]
    precision = tp / accepted
    if n_positive == 0:
        nan = float("nan")
        return PrecisionRecall(threshold, precision, np.full_like(precision, nan), nan, nan, 0)
    recall = tp / n_positive
    auc = float(np.sum(np.diff(np.r_[0.0, recall]) * precision))
    with np.errstate(invalid="ignore", divide="ignore"):
        f1 = np.where(tp > 0, 2 * precision * recall / (precision + recall), 0.0)
    return PrecisionRecall(threshold, precision, recall, auc, float(f1.max()), n_positive)


def score_matrix(new_memory: Callable[[], Any], reference_vectors, query_vectors,
                 progress_desc: str | None = None) -> np.ndarray:
    """Familiarity of every query vector to every reference vector under a memory.

    Parameters
    ----------
    new_memory : callable
        Returns an unfitted memory (e.g. :meth:`famcli.model.FamiliarityModel.new_memory`).
        A perfect memory gives ``−SSD(query, reference)`` (thesis eq. 1) for
        every pair. Any other memory is fitted on each reference vector alone (a
        fresh one per frame, as ``analyze rotation`` fits one per trained view)
        and scores every query; the copies share their parameters and seed (so
        their initial weights), and a memory that standardises its inputs
        (Infomax) gets one standardisation for all of them, learned from every
        reference vector, so that their familiarities are on one scale and can
        be ranked against each other.
    reference_vectors : ndarray (n_reference, d)
    query_vectors : ndarray (n_queries, d)
    progress_desc : str, optional
        Label of a progress bar over the reference frames (per-frame memories only).

    Returns
    -------
    ndarray (n_queries, n_reference) float32
    """
    from famcli.memory.perfect import scores_by_stored_views
    from famcli.infra.progress import progress

    R = np.asarray(reference_vectors, dtype=np.float32)
    Q = np.asarray(query_vectors, dtype=np.float32)
    memory = new_memory()
    if scores_by_stored_views(memory):
        return (0.0 - memory.fit(R).ssd(Q)).astype(np.float32)
    shared = memory.get_params().get("standardize", False)
    if shared:
        # Infomax's own rule (one mean and one s.d. over all values), over the whole reference traversal.
        offset, sd = float(R.mean(dtype=np.float64)), float(R.std(dtype=np.float64))
        scale = sd if sd > 0 else 1.0
        R, Q = (R - offset) / scale, (Q - offset) / scale
    out = np.empty((len(Q), len(R)), dtype=np.float32)
    frames = range(len(R))
    for r in progress(frames, desc=progress_desc, unit="frame") if progress_desc else frames:
        mem = new_memory()
        if shared:
            mem.set_params(standardize=False)
        out[:, r] = mem.fit(R[r : r + 1]).score_samples(Q)
    return out


def stored_score_matrix(memory, vectors) -> np.ndarray:
    """Familiarity of every vector to every view a fitted perfect memory stores: ``−SSD``, (n, n_stored) float64.

    Raises
    ------
    ParameterError
        (``memory``) for any other memory: an Infomax network gives one
        familiarity per view, not one per stored view.
    """
    from famcli.memory.perfect import scores_by_stored_views

    if not scores_by_stored_views(memory):
        raise ParameterError("memory", f"a familiarity per stored view needs a perfect memory; this one is "
                                       f"{getattr(memory, 'kind', type(memory).__name__)}, which gives one "
                                       "familiarity per view")
    return 0.0 - memory.ssd(vectors)


def stored_top_matches(memory, vectors, top_k: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``top_k`` stored views of a perfect memory that each vector matches best, and their familiarity.

    Ranked on :func:`stored_score_matrix` (ties: the earlier stored view
    first); the familiarities are then recomputed exactly in float64, as
    ``PerfectMemory.nearest`` does for the best one.

    Returns
    -------
    index : ndarray (n, min(top_k, n_stored)) int64
        Rows of the stored views, in training order.
    familiarity : ndarray (n, min(top_k, n_stored)) float64
    """
    X = np.asarray(vectors)
    index, _ = top_matches(stored_score_matrix(memory, X), top_k)
    stored = memory.vectors_
    familiarity = np.empty(index.shape)
    X64 = X.astype(np.float64)
    for j in range(index.shape[1]):
        diff = X64 - stored[index[:, j]]
        familiarity[:, j] = 0.0 - np.einsum("ij,ij->i", diff, diff)
    return index, familiarity


@dataclass(frozen=True)
class RouteMetrics:
    """Recognition results of one score matrix.

    Attributes
    ----------
    recall_at_k : ndarray (top_k,)
    precision_recall : PrecisionRecall
    match : ndarray (n_queries,) int64
        Each query's best reference frame.
    confidence : ndarray (n_queries,) float64
        Its score.
    correct : ndarray (n_queries,) bool
        Whether the match is a true reference frame.
    """

    recall_at_k: np.ndarray
    precision_recall: PrecisionRecall
    match: np.ndarray
    confidence: np.ndarray
    correct: np.ndarray

    def summary(self) -> dict[str, Any]:
        """recall@k, PR area and maximum F1 as plain numbers."""
        return {"recall_at_k": [float(v) for v in self.recall_at_k], "pr_auc": self.precision_recall.auc,
                "f1_max": self.precision_recall.f1_max}


def route_metrics(scores, ground_truth, top_k: int) -> RouteMetrics:
    """recall@k, the precision–recall curve and the best matches of a score matrix."""
    S = check_score_matrix(scores)
    T = _truth(ground_truth, S.shape)
    match, confidence = best_matches(S)
    return RouteMetrics(recall_at_k(S, T, top_k), precision_recall(S, T), match, confidence,
                        T[np.arange(len(S)), match])


def route_ground_truth(reference, query, tolerance_m: float | None = None,
                       tolerance_frames: int | None = None) -> np.ndarray:
    """:func:`route_truth` as a dense (len(query), len(reference)) bool matrix (small traversals)."""
    return route_truth(reference, query, tolerance_m, tolerance_frames).dense()


def metrics_from_reduction(reduction, has_truth: np.ndarray, top_k: int) -> RouteMetrics:
    """recall@k, the PR curve and the matches from each query's top-k (:class:`~famcli.analysis.route_blocks.QueryReduction`).

    The same numbers as :func:`route_metrics` of the whole matrix: recall@k needs only the rank of
    each query's best-ranked true frame when it is among the top k, and the PR curve each best match.
    """
    first_hit = reduction.first_hit
    k = np.arange(1, int(top_k) + 1)
    recall = ((first_hit[has_truth][None, :] < k[:, None]).mean(axis=1) if has_truth.any()
              else np.full(int(top_k), np.nan))
    match, confidence = reduction.top_index[:, 0], reduction.top_score[:, 0]
    correct = first_hit == 0
    pr = precision_recall_of_matches(confidence, correct, int(has_truth.sum()))
    return RouteMetrics(recall, pr, match, confidence, correct)


@dataclass
class RouteEvaluation:
    """Everything :func:`evaluate_route` found, per representation.

    Attributes
    ----------
    ground_truth : famcli.analysis.route_blocks.SparseTruth
        Each query's true reference frames.
    names : list of str
        The representations, in the order evaluated.
    single : dict name → RouteMetrics
        Single-frame matching.
    sequence : dict name → RouteMetrics
        After SeqSLAM sequence matching (empty without ``sequence_length``).
    reductions, sequence_reductions : dict name → QueryReduction
        Each query's top-k reference frames, their scores, the rank of the first true one, and the
        best true and false scores (single frames; after sequence matching).
    sequence_speed : dict name → ndarray (n_queries,) float64
        The relative speed of each query's chosen line.
    thumbnails, sequence_thumbnails : dict name → ScoreThumbnail
        The score matrices in bins of frames, for the figure.
    matrix_files : dict name → Path
        The memory-mapped ``.npy`` score matrices written (``matrix_paths``).
    chance_recall_at_k : ndarray (top_k,)
        Expected recall@k of random rankings (:func:`chance_recall_at_k`).
    timings_s : dict
        Seconds per stage: ``encode``, ``memories`` (fitting), ``score`` (the blocks: scores, selection,
        sequence search), ``evaluate`` (all of it).
    sequence_length : int or None
        The SeqSLAM sequence length, when sequence matching ran.
    block_rows : int
        Query rows scored at once.
    cached : dict role → list of str
        With a cache: the models whose ``reference`` and ``query`` vectors came from it.
    """

    ground_truth: Any
    names: list[str] = field(default_factory=list)
    single: dict[str, RouteMetrics] = field(default_factory=dict)
    sequence: dict[str, RouteMetrics] = field(default_factory=dict)
    reductions: dict[str, Any] = field(default_factory=dict)
    sequence_reductions: dict[str, Any] = field(default_factory=dict)
    sequence_speed: dict[str, np.ndarray] = field(default_factory=dict)
    thumbnails: dict[str, Any] = field(default_factory=dict)
    sequence_thumbnails: dict[str, Any] = field(default_factory=dict)
    matrix_files: dict[str, Any] = field(default_factory=dict)
    chance_recall_at_k: np.ndarray | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    sequence_length: int | None = None
    block_rows: int = 0
    cached: dict[str, list[str]] = field(default_factory=dict)

    @property
    def n_queries_with_truth(self) -> int:
        return int((self.ground_truth.counts() > 0).sum())

    def to_frame(self):
        """recall@k, PR area and maximum F1 as a tidy :class:`pandas.DataFrame` (the rows of ``table.csv``).

        Returns
        -------
        pandas.DataFrame
            Columns ``representation, matching`` (``single``, or ``sequences of L``), ``n_queries``
            (queries with a true reference frame), ``recall_at_1`` … ``recall_at_K`` (fractions),
            ``pr_auc``, ``f1_max``; one row per representation and matching, then a ``random
            ranking`` row (expected recall@k of random rankings; no PR area or F1: NaN).
        """
        import pandas as pd

        top_k = len(self.chance_recall_at_k)
        recall = [f"recall_at_{k}" for k in range(1, top_k + 1)]
        seq_label = f"sequences of {self.sequence_length}" if self.sequence_length else ""
        n_truth = self.n_queries_with_truth
        rows = []
        for name in self.names:
            for label, metrics in (("single", self.single), (seq_label, self.sequence)):
                if name in metrics:
                    m = metrics[name]
                    rows.append([name, label, n_truth, *[float(v) for v in m.recall_at_k],
                                 m.precision_recall.auc, m.precision_recall.f1_max])
        rows.append(["random ranking", "", n_truth, *[float(v) for v in self.chance_recall_at_k], float("nan"),
                     float("nan")])
        return pd.DataFrame(rows, columns=["representation", "matching", "n_queries", *recall, "pr_auc", "f1_max"])


def evaluate_route(
    reference,
    query,
    models: Mapping[str, Any],
    ground_truth,
    top_k: int = 10,
    sequence_length: int | None = None,
    speeds: Sequence[float] = SEQSLAM_SPEEDS,
    contrast_radius: int = SEQSLAM_CONTRAST_RADIUS,
    chunk_size: int = 256,
    progress: bool = True,
    memory_limit_bytes: int | None = None,
    matrix_paths: Mapping[str, Any] | None = None,
    scheduler: str | None = None,
    block_rows: int | None = None,
    dask_timeout: str | None = None,
    thumbnails: bool = True,
    cache_dir=None,
    metric: str = "ssd",
) -> RouteEvaluation:
    """Does a memory of the reference traversal recognise where each query frame is?

    The queries are scored in blocks of rows (:mod:`famcli.analysis.route_blocks`): memory is set by
    ``memory_limit_bytes``, not by the number of frames, and the results equal those of the whole
    score matrix (:func:`score_matrix`, :func:`route_metrics`, :func:`sequence_match_scores`).

    Parameters
    ----------
    reference, query : famcli.dataset.Dataset
        Two traversals of one route, frames in route order.
    models : mapping name → famcli.model.FamiliarityModel
        Unfitted; their memories are made with ``new_memory`` (see :func:`score_matrix`).
    ground_truth : SparseTruth or ndarray (len(query), len(reference)) bool
        From :func:`route_ground_truth`.
    top_k : int
        recall@k for k = 1 … top_k.
    sequence_length : int, optional
        With a length L, SeqSLAM sequence matching as well (:func:`sequence_match_scores`).
    speeds, contrast_radius
        SeqSLAM's relative speeds and contrast half-width.
    memory_limit_bytes : int, optional
        The working memory to plan for (default :func:`default_memory_limit_bytes`).
    matrix_paths : mapping name → path, optional
        Write these representations' whole score matrices to these files, as memory-mapped float32
        ``.npy`` (queries × reference), block by block.
    scheduler : str, optional
        A Dask scheduler's address: the query blocks are scored on its workers (the same bytes).
    block_rows : int, optional
        Query rows per block (default: as many as the memory limit allows, at most 256).
    dask_timeout : str, optional
        With ``scheduler``: how long to keep trying to reach it (:func:`famcli.sweep.dask_client`).
    thumbnails : bool
        Keep the score matrices in bins of frames for a figure (``RouteEvaluation.thumbnails``).
    cache_dir : path, optional
        Keep the encoded frames in ``cache_dir/vectors`` and take them from there when the dataset
        and the encoding are the same (:func:`famcli.encoding_cache.encode_cached`).
    metric : {"ssd", "mad"}
        A perfect memory's familiarity is minus the sum of squared differences (thesis eq. 1) or minus
        the mean absolute difference (SeqSLAM's sum of absolute differences, over the vector's length).

    Raises
    ------
    InputError
        An empty traversal, or a memory limit too small for one row of scores.
    """
    from famcli.analysis import route_run

    def new_result(truth) -> RouteEvaluation:
        return RouteEvaluation(ground_truth=truth, names=list(models), sequence_length=sequence_length,
                               chance_recall_at_k=chance_recall_from_counts(truth.counts(), truth.n_reference, top_k))

    return route_run.evaluate(new_result, metrics_from_reduction, reference, query, models, ground_truth, top_k,
                              sequence_length, speeds,
                              contrast_radius, chunk_size, progress, memory_limit_bytes, matrix_paths, scheduler,
                              block_rows, dask_timeout, thumbnails, cache_dir, metric)
