"""Mushroom-body familiarity memory: a rate-based model after Ardin, Peng, Mangan, Lagogiannis & Webb (2016).

Ardin et al., "Using an Insect Mushroom Body Circuit to Encode Route Memory in Complex Natural
Environments", PLoS Comput. Biol. 12(2): e1004683. Their network is spiking; this is its rate form::

    a_k = Σ_{j ∈ S_k} x_j                 Kenyon cell (KC) k sums |S_k| projection-neuron (PN) inputs
    s_k ∈ {0, 1}                          sparse coding (below)
    o   = Σ_k w_k s_k                     the one output neuron; w_k starts at 1
    training, each view:  w_k ← (1 − depression) · w_k   for the KCs it activates
    familiarity(x) = −o                   higher = more familiar (the output neuron's silence)

The PNs are the encoded vector x: raw pixels by default, at the paper's 36 × 10 (famcli.model.MB_RAW_SIZE),
but any representation works. Each KC's inputs S_k are ``inputs_per_kc`` distinct PNs drawn at random
(``random_state``), kept as an index array (``wiring_``, n_kcs × inputs_per_kc), not a matrix.

Sparse coding (``coding``):

- ``"threshold"`` (the paper's): a KC fires when its input exceeds one fixed threshold. In the paper the
  threshold is the PN→KC weight, tuned by hand so that about 200 of the 20,000 KCs fire (1 %). famcli sets it
  from the data instead, once, in ``fit``: θ is the value that ``active_fraction`` of all the training views'
  KC activations exceed, and ``s_k = a_k > θ``. A view then activates as many KCs as its inputs give (a dark
  view fewer, a bright one more); ``partial_fit`` keeps θ.
- ``"top-k"``: the k = round(``active_fraction`` · n_kcs) most active KCs of each view fire (ties go to the
  lower KC index), so every view activates k KCs.

Parameters from the paper: 20,000 KCs, 10 inputs per KC, about 1 % of KCs active, one output neuron,
weights that start at 1 and that one training view depresses (the paper's dopamine-gated rule, tuned for
one-shot learning: ``depression=1`` sets them to 0). famcli's choices where the paper has none: the
data-set threshold, the top-k alternative, and inputs drawn without repetition within a KC.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from famcli.infra.errors import ParameterError
from famcli.memory.base import Memory, check_vectors

__all__ = ["MushroomBody", "MB_CODINGS", "draw_wiring", "kc_activations", "kc_matrix", "sparse_code"]

#: The sparse codings :class:`MushroomBody` knows (module docstring).
MB_CODINGS = ("threshold", "top-k")

#: KC activations (views × KCs, float64) computed at once (32 MB).
_BLOCK_VALUES = 1 << 22
#: KCs per block of a threshold-coded score: a block's activations for a few hundred views stay in the cache.
_SCORE_BLOCK_KCS = 1024


def _is_int(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


def _is_real(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) and np.isfinite(v)


def kc_matrix(wiring: np.ndarray, n_features: int):
    """The wiring as a sparse (n_kcs, n_features) 0/1 matrix (scipy CSR): row k holds KC k's inputs."""
    from scipy import sparse

    n_kcs, per = wiring.shape
    return sparse.csr_matrix((np.ones(wiring.size), wiring.ravel(), np.arange(0, wiring.size + 1, per)),
                             shape=(n_kcs, n_features))


def kc_activations(X: np.ndarray, wiring: np.ndarray, matrix=None) -> np.ndarray:
    """KC inputs ``A[i, k] = Σ_j X[i, wiring[k, j]]`` (n, n_kcs) float64, summed over j in order.

    One sparse product (the wiring's :func:`kc_matrix`, or ``matrix`` if given) with the views as columns:
    scipy adds each KC's inputs in the wiring's order, so the sums are a loop over j's, bit for bit, at
    about a third of the time of one gather per input slot (famcli/bench/bench_memory.py).
    """
    if matrix is None:
        matrix = kc_matrix(wiring, np.shape(X)[1])
    return (matrix @ np.ascontiguousarray(np.asarray(X, dtype=np.float64).T)).T


def sparse_code(A: np.ndarray, coding: str, n_active: int, threshold: float) -> np.ndarray:
    """The active KCs (n, n_kcs) bool of activations A: above ``threshold``, or each row's ``n_active`` largest.

    Top-k ties go to the lower KC index: every KC above the k-th largest value, then the first KCs equal
    to it until k are active.
    """
    if coding == "threshold":
        return A > threshold
    n_kcs = A.shape[1]
    if n_active >= n_kcs:
        return np.ones(A.shape, dtype=bool)
    A = np.ascontiguousarray(A)  # rows in memory order: the partition runs along them
    kth = np.partition(A, n_kcs - n_active, axis=1)[:, n_kcs - n_active][:, None]  # each row's k-th largest
    active = A >= kth
    over = np.flatnonzero(active.sum(axis=1) > n_active)  # rows whose ties at the k-th value do not all fit
    if len(over):
        rows = A[over]
        ties = rows == kth[over]
        room = n_active - (rows > kth[over]).sum(axis=1, keepdims=True)
        active[over] = (rows > kth[over]) | (ties & (np.cumsum(ties, axis=1) <= room))
    return active


def draw_wiring(n_kcs: int, inputs_per_kc: int, n_features: int, rng: np.random.Generator) -> np.ndarray:
    """Each of ``n_kcs`` rows a uniformly random set of ``inputs_per_kc`` distinct inputs of ``n_features``, ascending
    (int32).

    Floyd's algorithm (Bentley & Floyd, "A sample of brilliance", CACM 30(9), 1987), one step for every KC at once:
    for j = n − k, …, n − 1 draw t in [0, j] and take t, or j if t is taken already. Every k-subset is equally
    likely, k draws per KC whatever n is; numpy has no batched draw without repetition.
    """
    chosen = np.empty((n_kcs, inputs_per_kc), dtype=np.int64)
    for i, j in enumerate(range(n_features - inputs_per_kc, n_features)):
        t = rng.integers(0, j + 1, size=n_kcs)
        taken = (chosen[:, :i] == t[:, None]).any(axis=1)
        chosen[:, i] = np.where(taken, j, t)
    return np.sort(chosen, axis=1).astype(np.int32)


class MushroomBody(Memory):
    """Mushroom-body (MB) familiarity memory, rate-based, after Ardin et al. 2016 (module docstring).

    Parameters
    ----------
    n_kcs : int, default 20000
        Kenyon cells (the paper: 20,000).
    inputs_per_kc : int, default 10
        Projection neurons each KC sums (the paper: 10), distinct within a KC; at most the vector length.
    active_fraction : float, default 0.01
        The fraction of KCs a view activates (the paper: about 200 of 20,000).
    coding : {"threshold", "top-k"}, default "threshold"
        One threshold set at ``fit`` for ``active_fraction`` of the training activations (the paper's fixed
        threshold), or each view's k most active KCs.
    depression : float in (0, 1], default 1.0
        The fraction by which a training view lowers the output weights of the KCs it activates
        (1: to 0, the paper's one-shot learning).
    random_state : int, default 0
        Seed of the KC wiring.
    representation : dict, optional
        Parameters of the representation that produced the vectors.

    Attributes
    ----------
    wiring_ : ndarray (n_kcs, inputs_per_kc) int32
        Each KC's inputs, ascending.
    weights_ : ndarray (n_kcs,) float64
        KC → output weights.
    threshold_ : float
        θ of the threshold coding (NaN under top-k).
    n_samples_seen_ : int

    Examples
    --------
    Learn one view; the view itself is then the most familiar (its active KCs are silenced):

    >>> import numpy as np
    >>> X = np.random.default_rng(0).random((2, 360))
    >>> mb = MushroomBody(coding="top-k").fit(X[:1])
    >>> mb.score_samples(X).tolist()
    [0.0, -200.0]
    """

    kind = "mb"
    param_names = ("n_kcs", "inputs_per_kc", "active_fraction", "coding", "depression", "random_state")
    param_checks = {
        "n_kcs": (lambda v: _is_int(v) and v >= 1, "a whole number of Kenyon cells, at least 1"),
        "inputs_per_kc": (lambda v: _is_int(v) and v >= 1, "a whole number of inputs, at least 1"),
        "active_fraction": (lambda v: _is_real(v) and 0 < v <= 1, "a fraction in (0, 1]"),
        "coding": (lambda v: v in MB_CODINGS, f"one of {', '.join(MB_CODINGS)}"),
        "depression": (lambda v: _is_real(v) and 0 < v <= 1, "a fraction in (0, 1]"),
        "random_state": (lambda v: v is None or _is_int(v), "a whole number (or null)"),
    }

    def __init__(self, n_kcs: int = 20000, inputs_per_kc: int = 10, active_fraction: float = 0.01,
                 coding: str = "threshold", depression: float = 1.0, random_state: int | None = 0,
                 representation: dict[str, Any] | None = None):
        super().__init__(representation)
        # Recorded as given; fit checks them (scikit-learn's convention).
        self.n_kcs = n_kcs
        self.inputs_per_kc = inputs_per_kc
        self.active_fraction = active_fraction
        self.coding = coding
        self.depression = depression
        self.random_state = random_state

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "weights_")

    @property
    def n_active(self) -> int:
        """k, the KCs a view activates under top-k coding: round(active_fraction · n_kcs), at least 1."""
        return max(1, int(round(self.active_fraction * self.n_kcs)))

    def _check_params(self) -> None:
        for name in ("n_kcs", "inputs_per_kc"):
            value = getattr(self, name)
            if not _is_int(value):
                raise ParameterError(name, f"{name} must be a whole number, got {value!r}")
            if value < 1:
                raise ParameterError(name, f"{name} must be at least 1, got {value}")
        for name in ("active_fraction", "depression"):
            value = getattr(self, name)
            if not (_is_real(value) and 0 < value <= 1):
                raise ParameterError(name, f"{name} must be a fraction in (0, 1], got {value!r}")
        if self.coding not in MB_CODINGS:
            raise ParameterError("coding", f"unknown sparse coding {self.coding!r} (known: {', '.join(MB_CODINGS)})")
        if self.random_state is not None and not _is_int(self.random_state):
            raise ParameterError("random_state", f"random_state must be a whole number or None, got {self.random_state!r}")

    def _wire(self, n_features: int) -> np.ndarray:
        """Each KC's ``inputs_per_kc`` distinct inputs, drawn from ``random_state`` (ascending, int32)."""
        from famcli.infra.limits import check_memory

        if self.inputs_per_kc > n_features:
            raise ParameterError("inputs_per_kc", f"inputs_per_kc {self.inputs_per_kc} is more than the "
                                                  f"{n_features} values of a vector: choose at most {n_features}")
        # the wiring and weights, and a block of activations with its codes and the threshold's candidates
        check_memory(4.0 * self.n_kcs * self.inputs_per_kc + 8.0 * self.n_kcs + 4 * 8.0 * max(_BLOCK_VALUES, self.n_kcs),
                     f"a mushroom body of {self.n_kcs:,} Kenyon cells", param="n_kcs", advice="choose fewer KCs")
        return draw_wiring(self.n_kcs, self.inputs_per_kc, n_features, np.random.default_rng(self.random_state))

    def _blocks(self, n: int):
        step = max(1, _BLOCK_VALUES // self.n_kcs)
        return range(0, n, step), step

    def _kc_matrix(self):
        """:func:`kc_matrix` of the wiring, made once per wiring (fit and load replace the wiring)."""
        cache = getattr(self, "_matrix_cache", None)
        if cache is None or cache[0] is not self.wiring_:
            cache = self._matrix_cache = (self.wiring_, kc_matrix(self.wiring_, self.n_features_in_))
        return cache[1]

    def _live_blocks(self) -> list:
        """The threshold score's wiring: (CSR rows, weights) of the KCs whose weight is above 0, in blocks of
        ``_SCORE_BLOCK_KCS``. A KC of weight 0 adds nothing to the output, so it is not summed at all (after one-shot
        learning of a route, most of the KCs); made again when the wiring or the weights change."""
        cache = getattr(self, "_live_cache", None)
        if (cache is None or cache[0] is not self.wiring_ or cache[1].shape != self.weights_.shape
                or not np.array_equal(cache[1], self.weights_)):
            live = np.flatnonzero(self.weights_ > 0)
            matrix, weights = self._kc_matrix()[live], self.weights_[live]
            blocks = [(matrix[a : a + _SCORE_BLOCK_KCS], weights[a : a + _SCORE_BLOCK_KCS])
                      for a in range(0, len(live), _SCORE_BLOCK_KCS)]
            cache = self._live_cache = (self.wiring_, self.weights_.copy(), blocks)
        return cache[2]

    def _output(self, X: np.ndarray) -> np.ndarray:
        """The output neuron's input o (n,) for the views X."""
        if self.coding != "threshold":
            return self._active(X) @ self.weights_
        XT = np.ascontiguousarray(np.asarray(X, dtype=np.float64).T)
        out = np.zeros(len(X))
        for matrix, weights in self._live_blocks():
            out += weights @ ((matrix @ XT) > self.threshold_)
        return out

    def _activations(self, X: np.ndarray) -> np.ndarray:
        return kc_activations(X, self.wiring_, self._kc_matrix())

    def _active(self, X: np.ndarray) -> np.ndarray:
        return sparse_code(self._activations(X), self.coding, self.n_active, self.threshold_)

    # -- fitting -------------------------------------------------------------
    def fit(self, X: np.ndarray, y: None = None) -> "MushroomBody":
        """Wire the KCs, set the threshold from X (threshold coding), then learn X."""
        self._check_params()
        X = check_vectors(X)
        if len(X) == 0:
            raise ParameterError("X", "cannot fit a mushroom body on no vectors (the selection is empty)")
        self.n_features_in_ = X.shape[1]
        self.wiring_ = self._wire(self.n_features_in_)
        self.threshold_ = float("nan")
        if self.coding == "threshold":
            self.threshold_ = self._fitted_threshold(X)
        self.weights_ = np.ones(self.n_kcs)
        self.n_samples_seen_ = 0
        return self._learn(X)

    def _fitted_threshold(self, X: np.ndarray) -> float:
        """θ with ``active_fraction`` of the training activations above it: of the N = views × KCs activations
        in ascending order, the one just below the m = round(f·N) largest (m at least 1).

        Block by block, only the m + 1 largest values seen so far are kept (memory bounded by m, not N).
        """
        N = len(X) * self.n_kcs
        m = max(1, int(round(self.active_fraction * N)))
        if m >= N:
            return float(np.nextafter(self._activation_min(X), -np.inf))  # every activation above it
        kept = np.empty(0)
        blocks, step = self._blocks(len(X))
        for a in blocks:
            values = np.concatenate([kept, self._activations(X[a : a + step]).ravel()])
            if values.size > m + 1:
                values = np.partition(values, values.size - m - 1)[values.size - m - 1 :]
            kept = values
        return float(kept.min())

    def _activation_min(self, X: np.ndarray) -> float:
        blocks, step = self._blocks(len(X))
        return min(float(self._activations(X[a : a + step]).min()) for a in blocks)

    def partial_fit(self, X: np.ndarray, y: None = None) -> "MushroomBody":
        """Learn X as well, with the wiring and threshold kept (fits if unfitted)."""
        if not self.is_fitted:
            return self.fit(X)
        self._check_params()
        return self._learn(self._check_X(X))

    def _learn(self, X: np.ndarray) -> "MushroomBody":
        """w_k ← (1 − depression)^c_k · w_k, c_k the views of X that activate KC k (the order of the views does
        not matter: a view's active KCs do not depend on the weights)."""
        counts = np.zeros(self.n_kcs, dtype=np.int64)
        blocks, step = self._blocks(len(X))
        for a in blocks:
            counts += self._active(X[a : a + step]).sum(axis=0)
        self.weights_ *= np.power(1.0 - float(self.depression), counts)
        self.n_samples_seen_ += len(X)
        return self

    # -- scoring -------------------------------------------------------------
    def score_samples(self, X: np.ndarray) -> np.ndarray:
        """Familiarity −o of every row of X (n,): minus the output neuron's input, higher = more familiar."""
        X = self._check_X(X)
        out = np.empty(len(X))
        blocks, step = self._blocks(len(X))
        for a in blocks:
            # 0 − o, not −o: a silent output is familiarity 0, not −0 (which a CSV would print as "-0")
            out[a : a + step] = np.subtract(0.0, self._output(X[a : a + step]))
        return out

    def score_rotations(self, X: np.ndarray, width_px: int) -> np.ndarray:
        """Familiarity of every column rotation of every row of X, read as (h, w) panoramas.

        Returns ``F`` (n, w) with ``F[j, k]`` = :meth:`score_samples` of
        ``np.roll(X[j].reshape(h, w), k, axis=1)``: the rotations are gathered and scored as views.
        """
        from famcli.memory.rotation import roll_indices

        X = self._check_X(X)
        w = int(width_px)
        if w < 1 or self.n_features_in_ % w:
            raise ParameterError("width_px", f"width_px {width_px} does not divide the {self.n_features_in_} "
                                             "values of a view")
        rolls = roll_indices(self.n_features_in_ // w, w)  # (w, h·w): row k gathers the view rotated by k
        out = np.empty((len(X), w))
        per = max(1, _BLOCK_VALUES // (self.n_kcs * w))
        for a in range(0, len(X), per):
            views = X[a : a + per][:, rolls].reshape(-1, self.n_features_in_)
            out[a : a + per] = self.score_samples(views).reshape(-1, w)
        return out

    # -- persistence ---------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        arrays = {"wiring": self.wiring_, "weights": self.weights_, "n_features": np.array(self.n_features_in_),
                  "n_samples_seen": np.array(self.n_samples_seen_)}
        if self.coding == "threshold":  # top-k has no threshold (and a file holds no NaN)
            arrays["threshold"] = np.array(self.threshold_)
        return arrays

    @classmethod
    def _from_arrays(cls, params: dict, arrays: dict[str, np.ndarray], representation) -> "MushroomBody":
        mem = cls(**params, representation=representation)
        mem._check_params()
        wiring, weights = np.asarray(arrays["wiring"]), np.asarray(arrays["weights"])
        n_features = int(arrays["n_features"])
        if wiring.shape != (mem.n_kcs, mem.inputs_per_kc) or wiring.dtype.kind not in "iu":
            raise ValueError(f"wiring of shape {wiring.shape} ({wiring.dtype}) is not {mem.n_kcs} × "
                             f"{mem.inputs_per_kc} whole numbers")
        if n_features < mem.inputs_per_kc or wiring.min() < 0 or wiring.max() >= n_features:
            raise ValueError(f"the wiring names inputs outside the {n_features} values of a vector")
        if weights.shape != (mem.n_kcs,) or not np.isfinite(weights).all() or weights.min() < 0 or weights.max() > 1:
            raise ValueError(f"weights of shape {weights.shape} are not {mem.n_kcs} numbers in [0, 1]")
        mem.wiring_ = wiring.astype(np.int32)
        mem.weights_ = weights.astype(np.float64)
        mem.threshold_ = float(arrays["threshold"]) if mem.coding == "threshold" else float("nan")
        mem.n_features_in_ = n_features
        mem.n_samples_seen_ = int(arrays["n_samples_seen"])
        if mem.n_samples_seen_ < 1:
            raise ValueError(f"it has learned no views (n_samples_seen {mem.n_samples_seen_})")
        return mem
