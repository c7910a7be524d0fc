"""Route recognition in blocks of queries: memory set by a limit, not by the number of frames.

Two traversals of a survey (35,000 frames each, as a season of the Nordland railway) have a score
matrix of 1.2·10⁹ familiarities, 4.9 GB in float32. What ``analyze route`` reports needs far less
per query frame, so the queries are scored a block of rows at a time and each block is reduced
(:func:`reduce_queries`) to:

- the ``top_k`` best reference frames and their scores (recall@k, the matches, the PR curve);
- the rank of the best true reference frame among them;
- the best score at a true reference frame and at a false one (the margin a match is won by);
- with sequence matching, the same after SeqSLAM, computed on the block's rows and the L − 1 query
  rows before it: the band a line of L query frames ending in the block runs through.

Blocks start at multiples of ``block_rows`` from query 0, wherever a run starts: a range of
queries handed to a Dask cluster's worker scores the same blocks as one run here, and rescoring the
block before its start for the band, so the bytes are the same. Another block size changes the
scores' last bits (BLAS sums a product in an order that depends on the block's shape: about 1e-7
of a score) and so, rarely, the order of two nearly equal scores. Everything after the products is
row by row. The ground truth is sparse (:class:`SparseTruth`): a query's true reference frames,
not a queries × reference matrix of booleans.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from famcli.analysis.seqslam32 import contrast_normalise32, line_search32
from famcli.infra.errors import InputError, ParameterError

__all__ = ["SparseTruth", "SequenceSearch", "QueryScorer", "QueryReduction", "top_k_rows", "reduce_queries",
           "block_rows_for", "BYTES_PER_BLOCK_CELL", "MAX_BLOCK_ROWS", "default_memory_limit_bytes",
           "DEFAULT_MEMORY_FRACTION", "ScoreThumbnail", "THUMBNAIL_CELLS", "METRICS", "route_truth"]

#: Working memory per cell of a block (queries × reference), bytes, counted from the arrays alive at the
#: peak: the float32 scores and the float64 SSD they come from (and its copy), the contrast step's four
#: float64 arrays, the sequence search's float32 band and choices, the selection's int64 indices.
BYTES_PER_BLOCK_CELL = 80
#: Most query rows in one block: past a few hundred rows the products run no faster, and a smaller
#: block keeps the sequence search's arrays in the processor's cache.
MAX_BLOCK_ROWS = 256


def checked_positions(query_xy_m, reference_xy_m, tolerance_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Query and reference positions as (n, 2) float64 arrays and the tolerance as a float, refused (ParameterError)
    when the tolerance is not a distance ≥ 0 or a position is not finite: the checks of every ground truth by pose."""
    tolerance_m = float(tolerance_m)
    if not (np.isfinite(tolerance_m) and tolerance_m >= 0):
        raise ParameterError("tolerance_m", f"tolerance_m must be a distance ≥ 0, got {tolerance_m}")
    Q = np.asarray(query_xy_m, dtype=np.float64).reshape(-1, 2)
    R = np.asarray(reference_xy_m, dtype=np.float64).reshape(-1, 2)
    if not (np.isfinite(Q).all() and np.isfinite(R).all()):
        raise ParameterError("positions", "every frame needs a finite position x, y")
    return Q, R, tolerance_m


@dataclass(frozen=True)
class SparseTruth:
    """Which reference frames are right for each query frame, row by row (compressed sparse rows).

    Attributes
    ----------
    indptr : ndarray (n_queries + 1,) int64
        Query q's true reference frames are ``indices[indptr[q]:indptr[q + 1]]``, ascending.
    indices : ndarray (n_true,) int64
    n_reference : int
    """

    indptr: np.ndarray
    indices: np.ndarray
    n_reference: int

    @property
    def n_queries(self) -> int:
        return len(self.indptr) - 1

    @property
    def shape(self) -> tuple[int, int]:
        return self.n_queries, self.n_reference

    def counts(self) -> np.ndarray:
        """True reference frames per query, (n_queries,) int64."""
        return np.diff(self.indptr)

    def rows(self, q0: int, q1: int) -> np.ndarray:
        """Queries ``q0 … q1 − 1`` as a dense (q1 − q0, n_reference) bool block."""
        block = np.zeros((q1 - q0, self.n_reference), dtype=bool)
        a, b = self.indptr[q0], self.indptr[q1]
        row = np.repeat(np.arange(q1 - q0), np.diff(self.indptr[q0 : q1 + 1]))
        block[row, self.indices[a:b]] = True
        return block

    def dense(self) -> np.ndarray:
        """The whole (n_queries, n_reference) bool matrix (small traversals only)."""
        return self.rows(0, self.n_queries)

    @classmethod
    def from_dense(cls, truth) -> "SparseTruth":
        T = np.asarray(truth, dtype=bool)
        if T.ndim != 2:
            raise ParameterError("ground_truth", f"ground_truth must be a (queries, reference) matrix, got {T.shape}")
        rows, cols = np.nonzero(T)
        indptr = np.zeros(T.shape[0] + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=T.shape[0]), out=indptr[1:])
        return cls(indptr, cols.astype(np.int64), T.shape[1])

    @classmethod
    def by_order(cls, n_queries: int, n_reference: int, tolerance_frames: int) -> "SparseTruth":
        """Query q is reference frame r when ``|q − r| ≤ tolerance_frames`` (as :func:`ground_truth_by_order`)."""
        if int(tolerance_frames) != tolerance_frames or tolerance_frames < 0:
            raise ParameterError("tolerance_frames",
                                 f"tolerance_frames must be a whole number ≥ 0, got {tolerance_frames}")
        q = np.arange(int(n_queries))
        lo = np.clip(q - int(tolerance_frames), 0, n_reference)
        hi = np.clip(q + int(tolerance_frames) + 1, 0, n_reference)
        n = np.maximum(hi - lo, 0)
        indptr = np.zeros(len(q) + 1, dtype=np.int64)
        np.cumsum(n, out=indptr[1:])
        # each row's run lo … hi − 1: a global arange less each row's offset
        indices = np.arange(indptr[-1], dtype=np.int64) - np.repeat(indptr[:-1] - lo, n)
        return cls(indptr, indices, int(n_reference))

    @classmethod
    def by_pose(cls, query_xy_m, reference_xy_m, tolerance_m: float) -> "SparseTruth":
        """Reference frames within ``tolerance_m`` horizontally (as :func:`ground_truth_by_pose`, the same test).

        A k-d tree (scipy) finds the candidates within a slightly larger radius; each is then kept by
        the dense function's own arithmetic, ``(Δx)² + (Δy)² ≤ tolerance²``, so the two agree on every
        pair at the boundary.
        """
        from scipy.spatial import cKDTree

        Q, R, tolerance_m = checked_positions(query_xy_m, reference_xy_m, tolerance_m)
        reach = tolerance_m * (1 + 1e-9) + 1e-12
        if len(Q) and len(R):
            pairs = cKDTree(Q).sparse_distance_matrix(cKDTree(R), reach, output_type="ndarray")
            order = np.lexsort((pairs["j"], pairs["i"]))
            rows, cols = pairs["i"][order].astype(np.int64), pairs["j"][order].astype(np.int64)
        else:
            rows = cols = np.zeros(0, dtype=np.int64)
        d2 = ((Q[rows] - R[cols]) ** 2).sum(axis=1)
        keep = d2 <= tolerance_m * tolerance_m
        indptr = np.zeros(len(Q) + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows[keep], minlength=len(Q)), out=indptr[1:])
        return cls(indptr, cols[keep], len(R))


def _positions_m(dataset, role: str) -> np.ndarray:
    xy = dataset.frames[["x", "y"]].to_numpy(dtype=np.float64)
    missing = ~np.isfinite(xy).all(axis=1)
    if missing.any():
        raise ParameterError("tolerance_m", f"ground truth by pose needs x and y for every frame; {missing.sum()} of "
                                            f"{len(xy)} frames of the {role} {dataset.root} have none "
                                            "(match by order instead)")
    return xy


def route_truth(reference, query, tolerance_m: float | None = None, tolerance_frames: int | None = None):
    """The true reference frames of each query frame, by pose or by order (exactly one tolerance), sparse.

    Parameters
    ----------
    reference, query : famcli.dataset.Dataset
        Two traversals, frames in route order (the order of their frames.csv).
    tolerance_m : float, optional
        By pose: reference frames within this horizontal distance (:func:`famcli.analysis.route.ground_truth_by_pose`).
    tolerance_frames : int, optional
        By order: reference frames within this many positions (:func:`famcli.analysis.route.ground_truth_by_order`).

    Returns
    -------
    famcli.analysis.route_blocks.SparseTruth
        Memory in proportion to the true pairs, not to queries × reference.
    """
    if (tolerance_m is None) == (tolerance_frames is None):
        raise ParameterError("tolerance_m", "give exactly one of tolerance_m (by pose) and tolerance_frames (by order)")
    if tolerance_m is not None:
        return SparseTruth.by_pose(_positions_m(query, "query"), _positions_m(reference, "reference"), tolerance_m)
    return SparseTruth.by_order(len(query), len(reference), tolerance_frames)


@dataclass(frozen=True)
class SequenceSearch:
    """SeqSLAM's line search: ``length`` query frames, relative ``speeds``, the contrast ``radius``."""

    length: int
    speeds: tuple[float, ...]
    radius: int


class QueryScorer:
    """Rows of the score matrix, ``scores[q0:q1, :]`` float32, as :func:`famcli.analysis.route.score_matrix` gives them.

    A perfect memory is fitted once on every reference vector and gives −SSD (``metric="mad"``:
    minus the mean absolute difference, SeqSLAM's sum of absolute differences over the length). Any other memory
    is fitted on each reference vector alone, as ``score_matrix`` does, and those memories are
    kept (their bytes are :attr:`nbytes`) so that each block of queries only scores.
    """

    def __init__(self, new_memory: Callable[[], Any], reference_vectors, query_vectors,
                 progress_desc: str | None = None, memory_limit_bytes: int | None = None, metric: str = "ssd"):
        from famcli.memory.perfect import scores_by_stored_views

        self.R = np.asarray(reference_vectors, dtype=np.float32)
        self.Q = np.asarray(query_vectors, dtype=np.float32)
        memory = new_memory()
        self.per_frame: list | None = None
        self.metric = metric
        self.levels: tuple[np.ndarray, np.ndarray] | None = None
        if metric not in METRICS:
            raise ParameterError("metric", f"metric must be one of {', '.join(METRICS)}, got {metric!r}")
        if metric == "mad" and not scores_by_stored_views(memory):
            raise ParameterError("metric", f"a mean absolute difference is a perfect memory's score; this "
                                           f"memory is {getattr(memory, 'kind', type(memory).__name__)}")
        if metric == "mad":
            self.memory = None
            self.levels = _as_levels(self.R, self.Q)
            return
        if scores_by_stored_views(memory):
            self.memory = memory.fit(self.R)
            return
        self.memory = None
        self.offset, self.scale = 0.0, 1.0
        self.shared = bool(memory.get_params().get("standardize", False))
        if self.shared:
            # Infomax's own rule (one mean and one s.d. over all values), over the whole reference traversal.
            self.offset, sd = float(self.R.mean(dtype=np.float64)), float(self.R.std(dtype=np.float64))
            self.scale = sd if sd > 0 else 1.0
        self.per_frame = self._fit_each(new_memory, progress_desc, memory_limit_bytes)

    def _fit_each(self, new_memory, progress_desc, memory_limit_bytes) -> list:
        from famcli.infra.progress import progress

        R = (self.R - self.offset) / self.scale if self.shared else self.R
        fitted = []
        bar = progress(total=len(R), desc=progress_desc, unit="frame") if progress_desc else None
        try:
            for r in range(len(R)):
                mem = new_memory()
                if self.shared:
                    mem.set_params(standardize=False)
                fitted.append(mem.fit(R[r : r + 1]))
                if r == 0 and memory_limit_bytes is not None:
                    self._check_room(_array_bytes(fitted[0]), int(memory_limit_bytes))
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        return fitted

    def _check_room(self, per_memory: int, limit: int) -> None:
        """Refuse, after the first fit, memories that would not fit in the limit all together."""
        from famcli.infra.limits import format_bytes

        need = per_memory * self.n_reference + self.R.nbytes + self.Q.nbytes
        if need > limit:
            raise InputError(f"one memory per reference frame: {self.n_reference:,} memories of "
                             f"{format_bytes(per_memory)} need {format_bytes(need)}, above the memory limit of "
                             f"{format_bytes(limit)}: raise the memory limit, use fewer reference frames, or a "
                             "perfect memory (one for the whole traversal)")

    @property
    def n_queries(self) -> int:
        return len(self.Q)

    @property
    def n_reference(self) -> int:
        return len(self.R)

    def rows(self, q0: int, q1: int) -> np.ndarray:
        """Scores of queries ``q0 … q1 − 1`` against every reference frame, (q1 − q0, n_reference) float32."""
        Q = self.Q[q0:q1]
        if self.metric == "mad":
            return _minus_mad(Q, self.R, self.levels, q0, q1)
        if self.memory is not None:
            return (0.0 - self.memory.ssd(Q)).astype(np.float32)
        if self.shared:
            Q = (Q - self.offset) / self.scale
        out = np.empty((len(Q), self.n_reference), dtype=np.float32)
        for r, mem in enumerate(self.per_frame):
            out[:, r] = mem.score_samples(Q)
        return out

    def fixed_bytes(self) -> int:
        """Memory the scorer holds whatever the block: the vectors and the fitted memories."""
        total = self.R.nbytes + self.Q.nbytes + sum(a.nbytes for a in self.levels or ())
        if self.memory is not None:
            return total + _array_bytes(self.memory)
        return total + _array_bytes(self.per_frame[0]) * len(self.per_frame) if self.per_frame else total


#: What a perfect memory's familiarity is minus: the sum of squared differences (the thesis's eq. 1) or the
#: mean absolute difference (SeqSLAM's sum of absolute differences over the vector's length: the same ranking).
METRICS = ("ssd", "mad")
#: Reference rows per call of OpenCV's batchDistance (its Python binding sorts each row's K distances).
_SAD_BLOCK = 256


def _as_levels(R: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Both traversals as 8-bit levels when every value is a level / 255 (raw pixels as encoded), else None."""
    levels = []
    for X in (R, Q):
        k = np.rint(X * np.float32(255.0))
        if not (np.all((k >= 0) & (k <= 255)) and np.array_equal(k / np.float32(255.0), X)):
            return None
        levels.append(k.astype(np.uint8))
    return levels[0], levels[1]


def _minus_mad(Q: np.ndarray, R: np.ndarray, levels, q0: int, q1: int) -> np.ndarray:
    """−Σ|q − r| / d of queries ``q0 … q1 − 1`` against every reference vector (d values each), float32.

    On 8-bit levels the sums are exact integers (OpenCV's batchDistance, SIMD), then divided by 255 d;
    other vectors are summed in float32 by the same function. Each pair is summed alone: any block
    gives the same bytes.
    """
    import cv2

    if levels is not None:
        A, B, dtype = levels[1][q0:q1], levels[0], cv2.CV_32S
    else:
        A, B, dtype = Q, R, cv2.CV_32F
    out = np.empty((len(A), len(B)), dtype=np.float64)
    for a in range(0, len(B), _SAD_BLOCK):
        block = B[a : a + _SAD_BLOCK]
        dist, order = cv2.batchDistance(A, block, dtype, normType=cv2.NORM_L1, K=len(block))
        np.put_along_axis(out[:, a : a + len(block)], order, dist, axis=1)
    out /= (255.0 if levels is not None else 1.0) * R.shape[1]
    return (0.0 - out).astype(np.float32)


def _array_bytes(memory) -> int:
    """Bytes of a fitted memory's arrays (its attributes that are numpy arrays)."""
    return sum(v.nbytes for v in vars(memory).values() if isinstance(v, np.ndarray))


def top_k_rows(scores: np.ndarray, top_k: int) -> tuple[np.ndarray, np.ndarray]:
    """Each row's ``top_k`` largest values and their columns, best first; ties: the lower column first.

    The same selection as a stable sort of every row (:func:`famcli.analysis.route.top_matches`), by
    partial selection: O(n) per row, plus a sort of the ``top_k`` chosen.

    Returns
    -------
    index : ndarray (n_rows, min(top_k, n_columns)) int64
    value : ndarray (n_rows, min(top_k, n_columns)), the dtype of ``scores``
    """
    S = np.asarray(scores)
    n_rows, n = S.shape
    k = min(int(top_k), n)
    neg = 0.0 - S if S.dtype.kind == "f" else -S
    if k < n:
        chosen = np.argpartition(neg, k - 1, axis=1)[:, :k]
        kth = np.take_along_axis(neg, chosen, axis=1).max(axis=1)
        # partition picks any of the values tied with the k-th: where some tie was left out, take the lowest columns
        tied_all = (neg == kth[:, None]).sum(axis=1)
        tied_chosen = (np.take_along_axis(neg, chosen, axis=1) == kth[:, None]).sum(axis=1)
        for i in np.flatnonzero(tied_all > tied_chosen):
            better = np.flatnonzero(neg[i] < kth[i])
            ties = np.flatnonzero(neg[i] == kth[i])[: k - len(better)]
            chosen[i] = np.concatenate([better, ties])
    else:
        chosen = np.broadcast_to(np.arange(n), (n_rows, n)).copy()
    value = np.take_along_axis(neg, chosen, axis=1)
    order = np.lexsort((chosen, value), axis=1)
    index = np.take_along_axis(chosen, order, axis=1).astype(np.int64)
    return index, np.take_along_axis(S, index, axis=1)


@dataclass
class QueryReduction:
    """What the outputs need of each query's row of scores (single frames, or sequences).

    Attributes
    ----------
    top_index : ndarray (n, k) int64
        Best reference frames, best first (ties: the lower index).
    top_score : ndarray (n, k) float64
    first_hit : ndarray (n,) int64
        Rank (0-based) of the best-ranked true frame among the ``k``; ``k`` when none of them is true.
    best_true, best_false : ndarray (n,) float64
        Best score at a true reference frame and at a false one (NaN where there is none).
    speed_index : ndarray (n,) int64 or None
        Sequences only: the speed of the best match's line.
    """

    top_index: np.ndarray
    top_score: np.ndarray
    first_hit: np.ndarray
    best_true: np.ndarray
    best_false: np.ndarray
    speed_index: np.ndarray | None = None

    @classmethod
    def empty(cls, n: int, k: int, sequence: bool) -> "QueryReduction":
        return cls(np.zeros((n, k), dtype=np.int64), np.zeros((n, k)), np.zeros(n, dtype=np.int64),
                   np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, dtype=np.int64) if sequence else None)

    def put(self, at: int, other: "QueryReduction") -> None:
        """Copy ``other``'s rows in at row ``at``."""
        n = len(other.first_hit)
        for name in ("top_index", "top_score", "first_hit", "best_true", "best_false", "speed_index"):
            target = getattr(self, name)
            if target is not None:
                target[at : at + n] = getattr(other, name)

    @classmethod
    def concatenate(cls, parts: Sequence["QueryReduction"]) -> "QueryReduction":
        sequence = parts[0].speed_index is not None
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                     ("top_index", "top_score", "first_hit", "best_true", "best_false")),
                   speed_index=np.concatenate([p.speed_index for p in parts]) if sequence else None)


def _reduce(S: np.ndarray, truth: np.ndarray, top_k: int, speed: np.ndarray | None = None) -> QueryReduction:
    index, value = top_k_rows(S, top_k)
    hits = np.take_along_axis(truth, index, axis=1)
    first_hit = np.where(hits.any(axis=1), hits.argmax(axis=1), index.shape[1])
    lowest = np.finfo(S.dtype).min if S.dtype.kind == "f" else np.iinfo(S.dtype).min
    best_true = np.where(truth, S, lowest).max(axis=1).astype(np.float64)
    best_false = np.where(truth, lowest, S).max(axis=1).astype(np.float64)
    best_true[~truth.any(axis=1)] = np.nan
    best_false[truth.all(axis=1)] = np.nan
    chosen_speed = None if speed is None else speed[np.arange(len(S)), index[:, 0]].astype(np.int64)
    return QueryReduction(index, value.astype(np.float64), first_hit.astype(np.int64), best_true, best_false,
                          chosen_speed)


@dataclass
class _Sink:
    """Where a block's rows go besides the reduction: the matrix file, the figure's thumbnail."""

    matrix: np.ndarray | None = None
    thumbnail: Any = None
    sequence_thumbnail: Any = None
    on_rows: Callable[[int], None] | None = None
    extra: dict = field(default_factory=dict)


def reduce_queries(scorer: QueryScorer, truth: SparseTruth, q0: int, q1: int, top_k: int,
                   search: SequenceSearch | None = None, block_rows: int = MAX_BLOCK_ROWS,
                   sink: _Sink | None = None) -> tuple[QueryReduction, QueryReduction | None]:
    """Reduce queries ``q0 … q1 − 1``, a block of rows at a time, to what the outputs need.

    With a sequence search, the L − 1 query rows before ``q0`` are scored as well (the lines ending
    at ``q0`` run through them), and then carried from block to block. ``q0`` is a multiple of
    ``block_rows``: the blocks are those of a run from query 0, whatever range is asked for.

    Returns
    -------
    single, sequence : QueryReduction
        ``sequence`` is None without a search.
    """
    if block_rows < 1:
        raise ParameterError("block_rows", f"block_rows must be at least 1, got {block_rows}")
    if q0 % block_rows:
        raise ParameterError("q0", f"a range starts at a multiple of block_rows ({block_rows}), not at {q0}")
    k = min(int(top_k), scorer.n_reference)
    single = QueryReduction.empty(q1 - q0, k, False)
    sequence = QueryReduction.empty(q1 - q0, k, True) if search else None
    band = None  # contrast-normalised rows before the block, at most L − 1
    if search is not None and q0 > 0 and search.length > 1:
        # the blocks before q0 that hold the band's rows, scored whole as a run from query 0 scores them
        a = max(0, q0 - (search.length - 1))
        start = a - a % block_rows
        before = [scorer.rows(b0, min(q0, b0 + block_rows)) for b0 in range(start, q0, block_rows)]
        band = contrast_normalise32(np.concatenate(before), search.radius)[a - start:]
    for b0 in range(q0, q1, block_rows):
        b1 = min(q1, b0 + block_rows)
        S = scorer.rows(b0, b1)
        T = truth.rows(b0, b1)
        single.put(b0 - q0, _reduce(S, T, k))
        if sink is not None and sink.matrix is not None:
            sink.matrix[b0:b1] = S
        if sink is not None and sink.thumbnail is not None:
            sink.thumbnail.add(b0, S)
        if search is not None:
            Dh = contrast_normalise32(S, search.radius)
            rows = Dh if band is None else np.concatenate([band, Dh])
            first = b0 - (len(rows) - len(Dh))  # query index of the band's first row
            seq, which = line_search32(rows, first, len(Dh), search.length, search.speeds)
            sequence.put(b0 - q0, _reduce(seq, T, k, which))
            if sink is not None and sink.sequence_thumbnail is not None:
                sink.sequence_thumbnail.add(b0, seq)
            band = rows[-(search.length - 1):] if search.length > 1 else None
        if sink is not None and sink.on_rows is not None:
            sink.on_rows(b1 - b0)
    return single, sequence


#: Share of the memory available at the start that :func:`evaluate_route` plans to use by default.
DEFAULT_MEMORY_FRACTION = 0.5


def default_memory_limit_bytes() -> int:
    """:data:`DEFAULT_MEMORY_FRACTION` of the memory available now (8 GiB where it cannot be known)."""
    from famcli.infra.limits import available_memory_bytes

    available = available_memory_bytes()
    return int(DEFAULT_MEMORY_FRACTION * (available if available else 8 << 30))


def block_rows_for(n_reference: int, memory_bytes: int, fixed_bytes: int, what: str) -> int:
    """Query rows per block that keep the working memory within ``memory_bytes`` (at most :data:`MAX_BLOCK_ROWS`).

    Raises
    ------
    InputError
        When not even one row fits beside the ``fixed_bytes`` (the vectors and memories).
    """
    from famcli.infra.limits import format_bytes

    per_row = BYTES_PER_BLOCK_CELL * max(1, n_reference)
    rows = (memory_bytes - fixed_bytes) // per_row
    if rows < 1:
        raise InputError(f"{what} needs {format_bytes(fixed_bytes + per_row)} at least (the encoded frames and "
                         f"memories, and one row of {n_reference:,} scores), above the memory limit of "
                         f"{format_bytes(memory_bytes)}: raise the memory limit, or use fewer frames")
    return int(min(MAX_BLOCK_ROWS, rows))


#: Most cells a side of a score-matrix figure: a longer traversal is shown in bins of frames.
THUMBNAIL_CELLS = 1000


class ScoreThumbnail:
    """A queries × reference score matrix for a figure, each row scaled to 0 … 1, in bins of frames.

    Up to :data:`THUMBNAIL_CELLS` frames a side every cell is a frame; beyond, a cell is the mean of
    the scaled scores of a square-ish bin of frames, filled block by block (:meth:`add`).
    """

    def __init__(self, n_queries: int, n_reference: int, cells: int = THUMBNAIL_CELLS):
        self.n_queries, self.n_reference = n_queries, n_reference
        self.row_bin = -(-n_queries // cells)
        self.col_bin = -(-n_reference // cells)
        self.col_starts = np.arange(0, n_reference, self.col_bin)
        col_counts = np.diff(np.r_[self.col_starts, n_reference]).astype(np.float64)
        self._col_counts = col_counts
        n_rb = -(-n_queries // self.row_bin)
        self.sum = np.zeros((n_rb, len(self.col_starts)))
        self.rows = np.zeros(n_rb)

    def add(self, q0: int, scores: np.ndarray) -> None:
        """Add the rows of queries ``q0 … q0 + len(scores) − 1``."""
        S = np.asarray(scores, dtype=np.float64)
        lo = S.min(axis=1, keepdims=True)
        span = S.max(axis=1, keepdims=True) - lo
        shown = (S - lo) / np.where(span > 0, span, 1.0)
        pooled = np.add.reduceat(shown, self.col_starts, axis=1) / self._col_counts
        bins = (q0 + np.arange(len(S))) // self.row_bin
        np.add.at(self.sum, bins, pooled)
        np.add.at(self.rows, bins, 1.0)

    def image(self) -> np.ndarray:
        """The binned matrix, (row bins, column bins) float64 in 0 … 1."""
        return self.sum / np.maximum(self.rows, 1.0)[:, None]

    def truth(self, truth: SparseTruth) -> np.ndarray:
        """Which bins hold a true pair: the ground-truth band at the thumbnail's bins, bool."""
        out = np.zeros(self.sum.shape, dtype=bool)
        rows = np.repeat(np.arange(truth.n_queries), truth.counts())
        out[rows // self.row_bin, truth.indices // self.col_bin] = True
        return out
