"""Sequence matching after SeqSLAM (Milford & Wyeth 2012), on a difference or score matrix.

Each difference is normalised by the mean and standard deviation of its neighbours along the reference
(:func:`local_contrast_normalise`), then each query is scored against each reference frame by the best
straight line of ``length`` query frames through the normalised matrix, over a set of relative speeds
(:func:`sequence_scores`; :func:`sequence_match_scores` on familiarities, higher = more familiar).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from famcli.infra.errors import ParameterError

__all__ = ["check_score_matrix", "local_contrast_normalise", "sequence_scores", "sequence_match_scores", "SEQSLAM_SPEEDS",
           "SEQSLAM_CONTRAST_RADIUS"]

#: Relative speeds (reference frames per query frame) SeqSLAM searches by default (v_min 0.8 … v_max 1.2).
SEQSLAM_SPEEDS = (0.8, 0.9, 1.0, 1.1, 1.2)
#: Half-width, in reference frames, of SeqSLAM's local contrast window (OpenSeqSLAM's R_window = 10: ±5 frames).
SEQSLAM_CONTRAST_RADIUS = 5


def check_score_matrix(scores, name: str = "scores") -> np.ndarray:
    """``scores`` as a non-empty, finite (queries, reference) float64 matrix, else a ParameterError naming ``name``."""
    S = np.asarray(scores, dtype=np.float64)
    if S.ndim != 2 or S.shape[0] == 0 or S.shape[1] == 0:
        raise ParameterError(name, f"{name} must be a non-empty (queries, reference) matrix, got shape {S.shape}")
    if not np.isfinite(S).all():
        raise ParameterError(name, f"{name} contains NaN or infinite values")
    return S


def local_contrast_normalise(differences, radius: int = SEQSLAM_CONTRAST_RADIUS) -> np.ndarray:
    """SeqSLAM's local contrast enhancement of a difference matrix, along each query's row.

    Each difference ``D[q, r]`` becomes ``(D[q, r] − μ) / σ`` with μ and σ the
    mean and sample standard deviation (n − 1, as MATLAB's ``std``) of
    ``D[q, r − radius … r + radius]`` (clipped at the ends of the reference),
    as OpenSeqSLAM does. A flat neighbourhood (σ = 0) gives 0.

    Parameters
    ----------
    differences : array_like (n_queries, n_reference)
        Lower = more alike (e.g. minus familiarity).
    radius : int
        Half-width of the neighbourhood in reference frames (≥ 1: 2·radius + 1 frames).

    Returns
    -------
    ndarray (n_queries, n_reference) float64
    """
    D = check_score_matrix(differences, "differences")
    if int(radius) != radius or radius < 1:
        raise ParameterError("radius", f"radius must be a whole number ≥ 1, got {radius}")
    half = int(radius)
    n = D.shape[1]
    # Window sums from cumulative sums; values centred on the row mean keep the variance accurate.
    Dc = D - D.mean(axis=1, keepdims=True)
    c1 = np.concatenate([np.zeros((len(D), 1)), np.cumsum(Dc, axis=1)], axis=1)
    c2 = np.concatenate([np.zeros((len(D), 1)), np.cumsum(Dc * Dc, axis=1)], axis=1)
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    count = (hi - lo).astype(np.float64)
    s1 = c1[:, hi] - c1[:, lo]
    s2 = c2[:, hi] - c2[:, lo]
    mean = s1 / count
    with np.errstate(invalid="ignore", divide="ignore"):
        var = np.where(count > 1, (s2 - s1 * mean) / (count - 1), 0.0)
    sd = np.sqrt(np.clip(var, 0.0, None))
    # Rounding leaves a flat window a σ of ~1e-8 of its level: treat that as flat.
    flat = sd <= 1e-9 * (np.abs(D).max(axis=1, keepdims=True) + 1e-300)
    return np.where(flat, 0.0, (Dc - mean) / np.where(flat, 1.0, sd))


def sequence_scores(differences, length: int, speeds: Sequence[float] = SEQSLAM_SPEEDS,
                    outside: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Score every (query, reference) pair by the best straight line through a difference matrix.

    For query ``q`` and reference frame ``r`` a line of relative speed ``v``
    (reference frames per query frame) ends at ``(q, r)`` and runs back through
    ``(q − t, r − ⌊v·t + ½⌋)`` for t = 0 … L − 1 (Milford & Wyeth 2012: the
    most recent query frames). Its value is the mean of the L differences along
    it, where a point outside the matrix (before the first query, beyond either
    end of the reference) counts as ``outside``: after
    :func:`local_contrast_normalise`, 0 is the local mean, so a line that leaves
    the matrix is neither excluded nor helped, and the first queries, with fewer
    frames behind them, get proportionally less confident scores. The score is
    minus the smallest value over the speeds, so higher = better, as for
    familiarity.

    Parameters
    ----------
    differences : array_like (n_queries, n_reference)
        Lower = more alike; usually :func:`local_contrast_normalise` of minus the familiarity.
    length : int
        Query frames per line, L ≥ 1 (L = 1 gives minus ``differences``).
    speeds : sequence of float
        Relative speeds tried (negative for a traversal in the opposite direction).
    outside : float
        The difference a line point outside the matrix counts as.

    Returns
    -------
    scores : ndarray (n_queries, n_reference) float64
        Minus the best mean difference of a line ending at each pair.
    speed_index : ndarray (n_queries, n_reference) int64
        Position in ``speeds`` of the best line (the first one on ties).
    """
    D = check_score_matrix(differences, "differences")
    if int(length) != length or length < 1:
        raise ParameterError("length", f"length must be a whole number ≥ 1, got {length}")
    v_all = np.asarray(list(speeds), dtype=np.float64).ravel()
    if len(v_all) == 0 or not np.isfinite(v_all).all():
        raise ParameterError("speeds", f"speeds must be one or more finite numbers, got {list(speeds)}")
    if not np.isfinite(outside):
        raise ParameterError("outside", f"outside must be a finite number, got {outside}")
    nq, nr = D.shape
    L = int(length)
    best = np.full(D.shape, np.inf)
    which = np.zeros(D.shape, dtype=np.int64)
    for i, v in enumerate(v_all):
        total = np.zeros(D.shape)
        inside = np.zeros(D.shape)
        for t in range(min(L, nq)):
            # The point of the line ending at (q, r) t frames back is D[q − t, r − s]: the matrix shifted by (t, s).
            s = int(np.floor(v * t + 0.5))
            r0, r1 = max(0, s), min(nr, nr + s)
            if r0 < r1:
                total[t:, r0:r1] += D[: nq - t, r0 - s : r1 - s]
                inside[t:, r0:r1] += 1.0
        mean = (total + float(outside) * (L - inside)) / L
        better = mean < best
        best[better] = mean[better]
        which[better] = i
    return 0.0 - best, which


def sequence_match_scores(scores, length: int, speeds: Sequence[float] = SEQSLAM_SPEEDS,
                          radius: int = SEQSLAM_CONTRAST_RADIUS) -> tuple[np.ndarray, np.ndarray]:
    """SeqSLAM on a familiarity matrix: :func:`local_contrast_normalise` of minus the scores, then :func:`sequence_scores`.

    Returns the sequence scores (higher = better) and the index of each pair's best speed.
    """
    return sequence_scores(local_contrast_normalise(0.0 - check_score_matrix(scores), radius), length, speeds)


#: Largest queries × reference matrix :func:`evaluate_route` computes (float32: 100 MB per representation).
