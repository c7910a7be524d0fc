"""Independent references for every number famcli reports (issue 17): written from the thesis's
definitions (van Dalen 2016 §IV-A, eqs. 1–5; docs/architecture.md §5) as plain loops, sharing no code with famcli.

Tests compare famcli's outputs with these. They are deliberately naive (Python loops, float64,
no vectorisation tricks): a bug in famcli's fast code and a bug here are unlikely to agree.
"""

from __future__ import annotations

import math

import numpy as np


# --------------------------------------------------------------------------- rotation metrics

def climb(curve, start: int) -> int:
    """Hill-climb on a circular curve to a local maximum: step to the strictly higher neighbour
    (the higher of the two; a tie between the sides goes towards larger indices). No plateaus
    are looked across: callers use curves without equal neighbours on the way up."""
    f = [float(v) for v in curve]
    n = len(f)
    i = start % n
    while True:
        up, down = f[(i + 1) % n], f[(i - 1) % n]
        if up > f[i] and up >= down:
            i = (i + 1) % n
        elif down > f[i]:
            i = (i - 1) % n
        else:
            return i


def boa_walk(curve, trained: int) -> tuple[float, int, int, int]:
    """Basin of attraction by the thesis's definition, walked sample by sample.

    Climb from ``trained`` to the local maximum, then walk down each side while the next sample
    is not strictly higher (ties continue). BoA = (samples walked left + right) / n, 100 % when
    the walks together go all the way round.

    Returns (fraction, left index, right index, peak index).
    """
    f = [float(v) for v in curve]
    n = len(f)
    peak = climb(f, trained)
    walked = {}
    for direction in (+1, -1):
        steps, i = 0, peak
        while steps < n and not f[(i + direction) % n] > f[i]:
            i = (i + direction) % n
            steps += 1
        walked[direction] = steps
    if walked[+1] + walked[-1] >= n:
        return 1.0, (peak - walked[-1]) % n, (peak + walked[+1]) % n, peak
    return (walked[+1] + walked[-1]) / n, (peak - walked[-1]) % n, (peak + walked[+1]) % n, peak


def peak_ratio(curve) -> float:
    """Thesis eq. 5: (max − mean) / (max − min)."""
    f = [float(v) for v in curve]
    mean = math.fsum(f) / len(f)
    return (max(f) - mean) / (max(f) - min(f))


def pearson(a, b) -> float:
    """Pearson's r of two sequences, from its textbook formula."""
    a, b = [float(v) for v in a], [float(v) for v in b]
    ma, mb = math.fsum(a) / len(a), math.fsum(b) / len(b)
    cov = math.fsum((x - ma) * (y - mb) for x, y in zip(a, b))
    va = math.fsum((x - ma) ** 2 for x in a)
    vb = math.fsum((y - mb) ** 2 for y in b)
    return cov / math.sqrt(va * vb)


def neighbour_correlation(curve) -> float:
    """Pearson's r between F[i] and F[i+1], circularly (the thesis's correlation coefficient)."""
    f = list(curve)
    return pearson(f, f[1:] + f[:1])


def moving_average(curve, span_deg: float, step_deg: float) -> np.ndarray:
    """famcli's circular moving average (docs/architecture.md §5), written out sample by sample.

    ``w = round(span / step)`` samples; odd ``w``: equal weights over the ``w`` samples centred
    on each heading; even ``w``: ``w + 1`` samples, the two outermost at half weight, divided by
    ``w``; ``w <= 1``: the curve itself. Indices wrap.
    """
    f = [float(v) for v in curve]
    n = len(f)
    w = int(round(span_deg / step_deg))
    if w <= 1:
        return np.array(f)
    half = w // 2
    out = []
    for i in range(n):
        total = 0.0
        for k in range(-half, half + 1):
            weight = 0.5 if (w % 2 == 0 and abs(k) == half) else 1.0
            total += weight * f[(i + k) % n]
        out.append(total / w)
    return np.array(out)


def mean(values) -> float:
    v = [float(x) for x in values]
    return math.fsum(v) / len(v)


def sample_sd(values) -> float:
    """Sample standard deviation, n − 1 (MATLAB's ``std``)."""
    v = [float(x) for x in values]
    m = mean(v)
    return math.sqrt(math.fsum((x - m) ** 2 for x in v) / (len(v) - 1))


# --------------------------------------------------------------------------- memories

def neg_ssd(X, trained) -> np.ndarray:
    """Thesis eq. 1 against one trained vector: −Σ (x − v)², float64, row by row."""
    X = np.asarray(X, dtype=np.float64)
    v = np.asarray(trained, dtype=np.float64).ravel()
    return np.array([-math.fsum(((row - v) ** 2).tolist()) for row in X])


def perfect_memory_score(X, stored) -> np.ndarray:
    """−min over stored vectors of the SSD, by brute force (every pair, float64)."""
    X = np.asarray(X, dtype=np.float64)
    S = np.asarray(stored, dtype=np.float64)
    return np.array([-min(math.fsum(((x - s) ** 2).tolist()) for s in S) for x in X])


def infomax_scores(train, X, n_units: int = 200, epochs: int = 500, learning_rate: float = 1e-3,
                   seed: int = 0, order: str = "sample", init: str = "thesis", standardize: bool = True) -> np.ndarray:
    """Infomax (thesis eqs. 2–4) trained by the plain loop and scored, from the thesis's recipe.

    Inputs standardised by one mean and s.d. over all training values (``standardize=False``: as
    given); W ~ U(−0.5, 0.5) drawn from ``numpy.random.default_rng(seed)``, then, ``init="thesis"``,
    shifted and scaled so the per-unit sums have mean 0 and sample s.d. 1, or, ``init="baddeley"``,
    each unit's row z-scored on its own (MATLAB ``(w - mean(w, 2)) ./ std(w, 1, 2)``); each
    training vector presented ``epochs`` times in a row (``order="cycle"``: the whole set,
    ``epochs`` times over):
    h = Wx, y = tanh(h), W ← W + (η/M)(W − (y + h)(hᵀW)); familiarity −Σ|Wx|.
    """
    T = np.asarray(train, dtype=np.float64)
    X = np.asarray(X, dtype=np.float64)
    offset, scale = (T.mean(), T.std()) if standardize else (0.0, 1.0)
    scale = scale if scale > 0 else 1.0
    n_inputs = T.shape[1]
    W = np.random.default_rng(seed).uniform(-0.5, 0.5, size=(n_units, n_inputs))
    if init == "thesis":
        sums = W.sum(axis=1)
        W = (W - sums.mean() / n_inputs) / np.std(sums, ddof=1)
    else:
        rows = []
        for w in W:
            mu = math.fsum(w.tolist()) / n_inputs
            sd = math.sqrt(math.fsum(((w - mu) ** 2).tolist()) / n_inputs)
            rows.append((w - mu) / sd)
        W = np.array(rows)
    Ts = (T - offset) / scale
    schedule = ([x for x in Ts for _ in range(epochs)] if order == "sample"
                else [x for _ in range(epochs) for x in Ts])
    for x in schedule:
        h = W @ x
        y = np.tanh(h)
        W = W + (learning_rate / n_units) * (W - np.outer(y + h, h @ W))
    return np.array([-np.abs(W @ ((x - offset) / scale)).sum() for x in X])


# --------------------------------------------------------------------------- translation

def steepest_ascent(points_xy, familiarity, neighbours) -> np.ndarray:
    """Arrow per place to the neighbour of largest positive slope (rise / distance), zero if none rises.

    ``neighbours[i]`` lists the neighbour indices of place ``i``; of equally steep neighbours the
    one listed first wins.
    """
    p = np.asarray(points_xy, dtype=float)
    f = [float(v) for v in familiarity]
    out = np.zeros((len(p), 2))
    for i, nbrs in enumerate(neighbours):
        best, best_slope = None, 0.0
        for j in nbrs:
            slope = (f[j] - f[i]) / math.dist(p[i], p[j])
            if slope > best_slope:
                best, best_slope = j, slope
        if best is not None:
            out[i] = p[best] - p[i]
    return out


def grid_neighbour_lists(ix, iy) -> list[list[int]]:
    """8-neighbourhood of places at integer cells (ix, iy), each list in increasing place order."""
    cells = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(ix, iy))}
    return [sorted(cells[(a + dx, b + dy)] for dx in (-1, 0, 1) for dy in (-1, 0, 1)
                   if (dx, dy) != (0, 0) and (a + dx, b + dy) in cells) for a, b in zip(ix, iy)]


def local_optima(familiarity, neighbours) -> list[bool]:
    """Strict maxima: higher than every neighbour."""
    f = [float(v) for v in familiarity]
    return [all(f[i] > f[j] for j in nbrs) for i, nbrs in enumerate(neighbours)]


# --------------------------------------------------------------------------- HSV histograms

def hsv_histogram(hsv_pixels, bins: int, min_saturation: float) -> list[float]:
    """Thesis §6-2-3 by its definition, one pixel at a time: ``hsv_pixels`` an iterable of 8-bit
    (H, S, V); a pixel counts when S / 255 ≥ ``min_saturation``; hue bin ⌊H·B/256⌋, value bin
    ⌊V·B/256⌋; each half divided by the number of counted pixels (all zeros when none)."""
    hue, val, n = [0] * bins, [0] * bins, 0
    for h, s, v in hsv_pixels:
        if int(s) / 255 >= min_saturation - 1e-12:
            hue[int(h) * bins // 256] += 1
            val[int(v) * bins // 256] += 1
            n += 1
    return [c / n if n else 0.0 for c in hue + val]
