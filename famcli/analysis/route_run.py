"""The run behind :func:`famcli.analysis.route.evaluate_route`: encode, fit, score in blocks, measure.

Both traversals are encoded once; each model's memory is fitted on the reference
(:class:`~famcli.analysis.route_blocks.QueryScorer`); the queries are scored in blocks, here or on
the workers of a Dask cluster (ranges of whole blocks, so the bytes are the same); the reductions
become recall@k, the PR curve and the matches (:func:`~famcli.analysis.route.metrics_from_reduction`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from famcli.analysis.route_blocks import (QueryReduction, QueryScorer, ScoreThumbnail, SequenceSearch, SparseTruth,
                                          _Sink, block_rows_for, default_memory_limit_bytes, reduce_queries)
from famcli.infra.errors import InputError, ParameterError

__all__ = ["evaluate", "query_ranges"]

#: Ranges a Dask run cuts the queries into, per worker (a slow worker then holds up a quarter of its share).
RANGES_PER_WORKER = 4


def _check(reference, query, truth, top_k, sequence_length, speeds, contrast_radius) -> SparseTruth:
    from famcli.analysis.sequences import local_contrast_normalise, sequence_scores

    for role, ds in (("reference", reference), ("query", query)):
        if len(ds) == 0:
            raise InputError(f"the {role} {ds.root} has no frames")
    if int(top_k) != top_k or top_k < 1:
        raise ParameterError("top_k", f"top_k must be a whole number ≥ 1, got {top_k}")
    if not isinstance(truth, SparseTruth):
        T = np.asarray(truth, dtype=bool)
        if T.shape != (len(query), len(reference)):
            raise ParameterError("ground_truth", f"ground_truth has shape {T.shape}, the scores "
                                                 f"{(len(query), len(reference))}")
        truth = SparseTruth.from_dense(T)
    elif truth.shape != (len(query), len(reference)):
        raise ParameterError("ground_truth", f"ground_truth has shape {truth.shape}, the scores "
                                             f"{(len(query), len(reference))}")
    if sequence_length is not None:
        sequence_scores(np.zeros((1, 1)), sequence_length, speeds)  # check the parameters before any work
        local_contrast_normalise(np.zeros((1, 1)), contrast_radius)
    return truth


def query_ranges(n_queries: int, unit: int, n_ranges: int) -> list[tuple[int, int]]:
    """``n_queries`` cut into about ``n_ranges`` ranges whose starts are multiples of ``unit``."""
    units = -(-n_queries // unit)
    per = max(1, -(-units // max(1, n_ranges)))
    return [(a * unit, min(n_queries, (a + per) * unit)) for a in range(0, units, per)]


def _range_task(scorer, truth, q0, q1, top_k, search, block_rows, thumbnail_shape):
    """One Dask task: a range of queries, reduced, with its share of the figure's thumbnails (if any)."""
    sink = _Sink()
    if thumbnail_shape is not None:
        sink.thumbnail = ScoreThumbnail(*thumbnail_shape)
        sink.sequence_thumbnail = ScoreThumbnail(*thumbnail_shape) if search else None
    single, sequence = reduce_queries(scorer, truth, q0, q1, top_k, search, block_rows, sink)
    thumbs = [(t.sum, t.rows) if t is not None else None for t in (sink.thumbnail, sink.sequence_thumbnail)]
    return single, sequence, thumbs


def _on_dask(client, scorer, truth, top_k, search, block_rows, sink: _Sink, bar):
    from distributed import as_completed

    thumb = sink.thumbnail
    unit = int(np.lcm(block_rows, thumb.row_bin)) if thumb else block_rows  # whole blocks, whole thumbnail bins
    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    ranges = query_ranges(scorer.n_queries, unit, RANGES_PER_WORKER * n_workers)
    # hash=False: a key of its own per call (the same truth scattered for the next representation while this
    # one's is released would share its key and be lost)
    scorer_f, truth_f = client.scatter([scorer, truth], broadcast=True, hash=False)
    shape = (thumb.n_queries, thumb.n_reference) if thumb else None
    futures = [client.submit(_range_task, scorer_f, truth_f, q0, q1, top_k, search, block_rows, shape, pure=False)
               for q0, q1 in ranges]
    where = {f.key: r for f, r in zip(futures, ranges)}
    parts: dict[int, tuple] = {}
    for fut in as_completed(futures):
        try:
            single, sequence, thumbs = fut.result()
        except Exception as exc:  # noqa: BLE001 — the cluster's own failures (a worker lost, a task cancelled)
            if type(exc).__module__.split(".")[0] not in ("distributed", "asyncio", "concurrent"):
                raise
            raise InputError(f"the Dask cluster lost the scoring of queries {where[fut.key][0]:,}–"
                             f"{where[fut.key][1] - 1:,}: {type(exc).__name__}: {exc}") from None
        q0, q1 = where[fut.key]
        parts[q0] = (single, sequence)
        # each bin's rows are in one range: adding a range's sums to zeros keeps the bytes of one run
        for mine, theirs in zip((sink.thumbnail, sink.sequence_thumbnail), thumbs):
            if mine is not None and theirs is not None:
                mine.sum += theirs[0]
                mine.rows += theirs[1]
        bar.update(q1 - q0)
    order = sorted(parts)
    single = QueryReduction.concatenate([parts[q][0] for q in order])
    sequence = QueryReduction.concatenate([parts[q][1] for q in order]) if search else None
    return single, sequence


class _NoBar:
    """A progress bar that shows nothing (``progress=False``)."""

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _matrix_file(path, name: str, shape: tuple[int, int]) -> np.ndarray:
    from numpy.lib.format import open_memmap

    from famcli.infra.limits import check_disk_space

    check_disk_space(4.0 * shape[0] * shape[1], Path(path).parent,
                     f"the {name} score matrix ({shape[0]:,} × {shape[1]:,})", param="matrix_paths")
    return open_memmap(path, mode="w+", dtype=np.float32, shape=shape)


def _score_one(name, model, vectors, truth, top_k, search, limit, fixed, block_rows, matrix_path, client, progress,
               thumbnails, metric):
    from famcli.infra.progress import progress as bar_of

    ref, qry = vectors
    scorer = QueryScorer(model.new_memory, ref, qry, memory_limit_bytes=limit - (fixed - ref.nbytes - qry.nbytes),
                         metric=metric,
                         progress_desc=f"{name}: one memory per reference frame" if progress else None)
    rows = block_rows or block_rows_for(len(ref), limit, fixed + scorer.fixed_bytes(), f"{name}: scoring")
    sink = _Sink()
    if thumbnails:
        sink.thumbnail = ScoreThumbnail(len(qry), len(ref))
        sink.sequence_thumbnail = ScoreThumbnail(len(qry), len(ref)) if search else None
    if matrix_path is not None:
        sink.matrix = _matrix_file(matrix_path, name, (len(qry), len(ref)))
    bar = bar_of(total=len(qry), desc=f"{name}: scoring queries", unit="query") if progress else _NoBar()
    try:
        if client is not None:
            single, sequence = _on_dask(client, scorer, truth, top_k, search, rows, sink, bar)
        else:
            sink.on_rows = bar.update
            single, sequence = reduce_queries(scorer, truth, 0, len(qry), top_k, search, rows, sink)
    finally:
        bar.close()
    if sink.matrix is not None:
        sink.matrix.flush()
    return single, sequence, sink, rows


def evaluate(new_result, metrics_from_reduction, reference, query, models, ground_truth, top_k, sequence_length,
             speeds, contrast_radius, chunk_size, progress, memory_limit_bytes, matrix_paths, scheduler, block_rows,
             dask_timeout=None, thumbnails=True, cache_dir=None, metric="ssd"):
    """:func:`famcli.analysis.route.evaluate_route` (its parameters, in its order), given the two functions of
    :mod:`famcli.analysis.route` it fills its result with (passed in: that module imports this one).

    ``new_result(truth)`` makes the empty ``RouteEvaluation``; ``metrics_from_reduction`` is
    :func:`famcli.analysis.route.metrics_from_reduction`.
    """
    from famcli.frames import encode_frames

    truth = _check(reference, query, ground_truth, top_k, sequence_length, speeds, contrast_radius)
    if matrix_paths and scheduler:
        raise ParameterError("matrix_paths", "the score matrix is written on this machine: it cannot be written "
                                           "when the blocks are scored on a Dask cluster")
    search = (None if sequence_length is None else
              SequenceSearch(int(sequence_length), tuple(float(v) for v in speeds), int(contrast_radius)))
    limit = int(memory_limit_bytes) if memory_limit_bytes else default_memory_limit_bytes()
    result = new_result(truth)
    t0 = time.perf_counter()
    if cache_dir is not None:
        from famcli.encoding_cache import encode_cached

        ref_vectors, result.cached["reference"] = encode_cached(reference, models, cache_dir, chunk_size,
                                                                "encoding reference" if progress else None)
        qry_vectors, result.cached["query"] = encode_cached(query, models, cache_dir, chunk_size,
                                                            "encoding query" if progress else None)
    else:
        ref_vectors = encode_frames(reference, None, models, chunk_size, "encoding reference" if progress else None)
        qry_vectors = encode_frames(query, None, models, chunk_size, "encoding query" if progress else None)
    result.timings_s["encode"] = time.perf_counter() - t0
    fixed = sum(v.nbytes for v in (*ref_vectors.values(), *qry_vectors.values()))
    has_truth = truth.counts() > 0
    v_all = np.asarray(list(speeds), dtype=np.float64)
    client = None
    if scheduler:
        from famcli.sweep import dask_client

        client = dask_client(scheduler, dask_timeout)
    t1 = time.perf_counter()
    try:
        for name, model in models.items():
            single, sequence, sink, rows = _score_one(name, model, (ref_vectors[name], qry_vectors[name]), truth,
                                                      top_k, search, limit, fixed, block_rows,
                                                      (matrix_paths or {}).get(name), client,
                                                      progress, thumbnails, metric)
            result.block_rows = rows
            result.reductions[name] = single
            result.single[name] = metrics_from_reduction(single, has_truth, top_k)
            if sink.thumbnail is not None:
                result.thumbnails[name] = sink.thumbnail
            if sink.matrix is not None:
                result.matrix_files[name] = Path(matrix_paths[name])
                del sink.matrix  # the memory map closes: the file is complete
            if sequence is not None:
                result.sequence_reductions[name] = sequence
                result.sequence[name] = metrics_from_reduction(sequence, has_truth, top_k)
                result.sequence_speed[name] = v_all[sequence.speed_index]
                if sink.sequence_thumbnail is not None:
                    result.sequence_thumbnails[name] = sink.sequence_thumbnail
    finally:
        if client is not None:
            client.close()
    result.timings_s["score"] = time.perf_counter() - t1
    result.timings_s["evaluate"] = time.perf_counter() - t0
    return result
