"""Perfect memory (Baddeley et al. 2012; thesis eq. 1): store every view, match by SSD.

Familiarity of a view ``x`` against the stored views ``v_i``::

    F(x) = -min_i sum_j (x_j - v_ij)^2

computed for a batch of views at once as ``|x|^2 + |v|^2 - 2 x.v`` with one
matrix product (BLAS) per chunk of views.
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np

from famcli.infra.blas import SMALL_PRODUCT, one_blas_thread
from famcli.infra.errors import ParameterError
from famcli.memory.base import Memory, check_vectors

__all__ = ["PerfectMemory", "scores_by_stored_views"]

# Products below this many multiply-adds run on one BLAS thread (famcli/infra/blas.py).
_SMALL_PRODUCT = SMALL_PRODUCT
#: Stored views scored per product in :meth:`PerfectMemory.nearest` (a block stays in cache for many views).
_STORED_BLOCK = 8192
# Chunk the queries so that one chunk's (n_query x n_stored) distance block stays ~32 MB.
_BLOCK_ELEMENTS = 1 << 23


def scores_by_stored_views(memory) -> bool:
    """Whether ``memory`` scores as the perfect memory does, −SSD to its nearest stored view, so that the
    stored view and the SSD to every stored view mean something (a subclass that scores otherwise, as a
    plugin may, is scored through its own ``score_samples``)."""
    return isinstance(memory, PerfectMemory) and type(memory).score_samples is PerfectMemory.score_samples


class PerfectMemory(Memory):
    """Store every training vector; familiarity = minus the smallest SSD (thesis eq. 1).

    Parameters
    ----------
    representation : dict, optional
        Parameters of the representation that produced the vectors (recorded,
        checked when scoring; see :func:`famcli.memory.base.check_compatible`).

    Attributes
    ----------
    vectors_ : ndarray (n_stored, d) float32
        The stored vectors, in training order.
    n_features_in_ : int

    Notes
    -----
    Distances are computed as ``|x - mu|^2 + |v - mu|^2 - 2 (x - mu).(v - mu)``
    with ``mu`` the mean stored vector: centring does not change any SSD but
    keeps the float32 matrix product free of most of the cancellation that
    raw magnitudes would cause; the norms are accumulated in float64 and tiny
    negative results of rounding are clamped to 0. :meth:`nearest` and
    :meth:`score_samples` then recompute the SSD to the winning stored vector
    exactly in float64, so familiarity values are exact; only the ranking of
    stored views closer than float32 rounding (~1e-7 of their squared norms)
    can differ from an exact computation.

    Examples
    --------
    Two stored views; a view at (1, 0) is 1 away (squared) from both, (0.9, 1) nearest the second:

    >>> import numpy as np
    >>> memory = PerfectMemory().fit(np.array([[0.0, 0.0], [1.0, 1.0]], dtype=np.float32))
    >>> memory.score_samples(np.array([[1.0, 0.0]]))
    array([-1.])
    >>> index, familiarity = memory.nearest(np.array([[0.9, 1.0]]))
    >>> int(index[0]), round(float(familiarity[0]), 6)
    (1, -0.01)
    """

    kind = "perfect"
    param_names = ()

    def __init__(self, representation: dict[str, Any] | None = None):
        super().__init__(representation)

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "_raw")

    # -- fitting -------------------------------------------------------------
    def fit(self, X: np.ndarray, y: None = None) -> "PerfectMemory":
        """Store the vectors X (n, d), replacing any stored before."""
        X = check_vectors(X)
        if len(X) == 0:
            raise ParameterError("X", "cannot fit a perfect memory on no vectors (the selection is empty)")
        self.n_features_in_ = X.shape[1]
        # The centring vector only conditions the float32 product, so later partial_fit calls
        # keep it: appending never recomputes what is stored.
        self.mean_ = np.asarray(X, dtype=np.float32).mean(axis=0, dtype=np.float64).astype(np.float32)
        self._n = 0
        self._raw = np.empty((0, X.shape[1]), dtype=np.float32)
        self._centred = self._raw
        self._sq_norms = np.empty(0)
        self._append(X)
        return self

    def partial_fit(self, X: np.ndarray, y: None = None) -> "PerfectMemory":
        """Append the vectors X (n, d) to those stored (amortised O(n): buffers grow geometrically)."""
        if not self.is_fitted:
            return self.fit(X)
        self._append(self._check_X(X))
        return self

    def _append(self, X: np.ndarray) -> None:
        n_new = self._n + len(X)
        if n_new > len(self._raw):
            cap = max(n_new, 2 * len(self._raw), 64)
            for name in ("_raw", "_centred"):
                grown = np.empty((cap, self.n_features_in_), dtype=np.float32)
                grown[: self._n] = getattr(self, name)[: self._n]
                setattr(self, name, grown)
            sq = np.empty(cap)
            sq[: self._n] = self._sq_norms[: self._n]
            self._sq_norms = sq
        rows = slice(self._n, n_new)
        self._raw[rows] = X
        np.subtract(self._raw[rows], self.mean_, out=self._centred[rows])
        self._sq_norms[rows] = np.einsum("ij,ij->i", self._centred[rows], self._centred[rows], dtype=np.float64)
        self._n = n_new

    @property
    def vectors_(self) -> np.ndarray:
        """The stored vectors (n_stored, d) float32, in training order."""
        self.check_fitted()
        return self._raw[: self._n]

    @property
    def n_stored(self) -> int:
        return getattr(self, "_n", 0)

    # -- scoring -------------------------------------------------------------
    def ssd(self, X: np.ndarray) -> np.ndarray:
        """SSD of every row of X against every stored vector, (n, n_stored) float64."""
        X = self._check_X(X)
        out = np.empty((len(X), self.n_stored))
        for a, b, block in self._blocks(X):
            out[a:b] = block
        return out

    def _blocks(self, X: np.ndarray):
        step = max(1, _BLOCK_ELEMENTS // max(1, self.n_stored))
        for a in range(0, len(X), step):
            Xc = X[a : a + step].astype(np.float32) - self.mean_
            x_sq = np.einsum("ij,ij->i", Xc, Xc, dtype=np.float64)
            D = Xc @ self._centred[: self._n].T  # float32 BLAS
            D = x_sq[:, None] + self._sq_norms[None, : self._n] - 2.0 * D  # → float64
            np.maximum(D, 0.0, out=D)
            yield a, a + len(Xc), D

    def nearest(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Best stored view for every row of X.

        Returns
        -------
        index : ndarray (n,) int64
            Row of the stored vector with the smallest SSD (first one on ties).
        score : ndarray (n,) float64
            Familiarity, ``-SSD`` to that vector.
        """
        X = self._check_X(X)
        index = np.empty(len(X), dtype=np.int64)
        score = np.empty(len(X))
        n = self._n
        small = len(X) * n * self.n_features_in_ < _SMALL_PRODUCT
        # Stored views in blocks of _STORED_BLOCK rows (6 MB at d = 192): each block is read from memory
        # once per block of views, not once per few views; one score buffer of at most _BLOCK_ELEMENTS.
        stored_step = max(1, min(n, _STORED_BLOCK))
        step = max(1, _BLOCK_ELEMENTS // stored_step)
        sq = self._sq_norms[:n].astype(np.float32)
        stored = self._centred[:n]
        G = np.empty((min(step, len(X)), stored_step), dtype=np.float32)
        with one_blas_thread() if small else contextlib.nullcontext():
            for a in range(0, len(X), step):
                # Ranking only: |x - mu|^2 is the same for every stored view of a row, so
                # argmin_i (|v_i - mu|^2 - 2 (x - mu).(v_i - mu)) needs no float64 temporaries.
                Xc = X[a : a + step].astype(np.float32) - self.mean_
                rows = np.arange(len(Xc))
                for s in range(0, n, stored_step):
                    g = G[: len(Xc), : min(n, s + stored_step) - s]
                    np.matmul(Xc, stored[s : s + stored_step].T, out=g)
                    g *= np.float32(-2.0)
                    g += sq[s : s + stored_step]
                    j = g.argmin(axis=1)
                    if s == 0:
                        best, idx = g[rows, j], j
                    else:  # strictly better only: the first stored view keeps ties, as one argmin would
                        v = g[rows, j]
                        better = v < best
                        best[better], idx[better] = v[better], j[better] + s
                index[a : a + len(Xc)] = idx
        # The float32 product ranks the stored views; the winning SSD is then recomputed exactly
        # in float64 (n x d work), so scores carry no cancellation error.
        diff = X.astype(np.float64) - self.vectors_[index]
        score[:] = 0.0 - np.einsum("ij,ij->i", diff, diff)  # 0.0 − … : no "-0" for exact matches
        return index, score

    def score_samples(self, X: np.ndarray) -> np.ndarray:
        """Familiarity ``-min_i SSD(x, v_i)`` of every row of X (n,), higher = more familiar."""
        return self.nearest(X)[1]

    # -- persistence ---------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        return {"vectors": self.vectors_}

    @classmethod
    def _from_arrays(cls, params: dict, arrays: dict[str, np.ndarray], representation) -> "PerfectMemory":
        vectors = arrays["vectors"]
        if vectors.ndim != 2 or len(vectors) == 0:
            raise ValueError(f"it stores no views (its vectors array has shape {vectors.shape})")
        mem = cls(representation=representation)
        mem.fit(vectors)
        return mem
