"""Infomax familiarity network (Lulham et al. 2011; Baddeley et al. 2012; thesis eqs. 2–4, ch. 5).

M novelty units over N inputs, weights W (M, N)::

    h = W x,  y = tanh(h)                                   (eq. 3)
    ΔW = (η / M) (W − (y + h)(hᵀ W))                         (eq. 4, Lee, Girolami & Sejnowski 1999)
    d(x) = −Σ_i |h_i|                                       (eq. 2; higher = more familiar)

Initialisation (thesis ch. 5): W ~ U(−0.5, 0.5), then normalised so that the
per-unit weight sums s_i = Σ_j w_ij have mean 0 and standard deviation 1 over
the M units: ``W ← (W − mean(s)/N) / sd(s)`` (sd with n − 1, as MATLAB's
``std``) — a shift of every weight by the same amount followed by one scale,
which maps s_i to (s_i − mean(s)) / sd(s).

Epochs (thesis ch. 5: "how many sequential times the weight is updated for each
training sequence"): by default each training vector is presented ``epochs``
times in a row before the next one (``order="sample"``), in training (route)
order; ``order="cycle"`` instead loops over the whole set ``epochs`` times.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.linalg import blas as _blas

from famcli._blas import one_blas_thread
from famcli.errors import InputError, ParameterError
from famcli.memory.base import Memory, as_matrix

__all__ = ["Infomax", "infomax_init_weights", "infomax_update"]

_ORDERS = ("sample", "cycle")


def infomax_init_weights(n_novelty: int, n_features: int, random_state: int | np.random.Generator | None = 0) -> np.ndarray:
    """Initial weights (M, N) float64: U(−0.5, 0.5), per-unit sums normalised to mean 0, s.d. 1.

    With a single unit (M = 1) the s.d. is undefined and only the mean is removed.
    """
    rng = np.random.default_rng(random_state)
    W = rng.uniform(-0.5, 0.5, size=(n_novelty, n_features))
    s = W.sum(axis=1)
    W -= s.mean() / n_features
    if n_novelty > 1:
        W /= s.std(ddof=1)
    return W


def infomax_update(W: np.ndarray, x: np.ndarray, learning_rate: float) -> np.ndarray:
    """One step of eq. 4 on weights W (M, N) for input x (N,); returns the new weights.

    A plain (allocating) transcription used as the reference of the fast
    training loop in :class:`Infomax`.
    """
    M = W.shape[0]
    h = W @ x
    y = np.tanh(h)
    return W + (learning_rate / M) * (W - np.outer(y + h, h @ W))


class Infomax(Memory):
    """Infomax novelty network as a familiarity memory.

    Parameters
    ----------
    n_novelty : int, default 200
        M, the number of novelty units (thesis closed loop: 200).
    epochs : int, default 500
        Presentations of each training vector (thesis closed loop: 500).
    learning_rate : float, default 1e-3
        η of eq. 4 (thesis ch. 5: 10⁻³).
    standardize : bool, default True
        Standardise inputs with one mean and one standard deviation over all
        values of the vectors given to :meth:`fit` (a scalar pair, so the
        pattern within each vector is kept and a single training vector is
        well defined); :meth:`partial_fit` keeps them fixed, so weights learned
        earlier stay valid. False: vectors are used as they are.
    order : {"sample", "cycle"}, default "sample"
        "sample": each vector ``epochs`` times in a row (thesis); "cycle": the
        whole set, ``epochs`` times over.
    random_state : int, default 0
        Seed of the weight initialisation.
    representation : dict, optional
        Parameters of the representation that produced the vectors.

    Attributes
    ----------
    weights_ : ndarray (M, N) float64
    offset_, scale_ : float
        Input standardisation: ``(x − offset_) / scale_``.
    n_samples_seen_ : int
    """

    kind = "infomax"
    param_names = ("n_novelty", "epochs", "learning_rate", "standardize", "order", "random_state")

    def __init__(
        self,
        n_novelty: int = 200,
        epochs: int = 500,
        learning_rate: float = 1e-3,
        standardize: bool = True,
        order: str = "sample",
        random_state: int | None = 0,
        representation: dict[str, Any] | None = None,
    ):
        super().__init__(representation)
        self.n_novelty = int(n_novelty)
        self.epochs = int(epochs)
        self.learning_rate = float(learning_rate)
        self.standardize = bool(standardize)
        self.order = order
        self.random_state = random_state

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "weights_")

    def _check_params(self) -> None:
        if self.n_novelty < 1:
            raise ParameterError("n_novelty", f"n_novelty (novelty units) must be at least 1, got {self.n_novelty}")
        if self.epochs < 1:
            raise ParameterError("epochs", f"epochs must be at least 1, got {self.epochs}")
        if not (self.learning_rate > 0 and math.isfinite(self.learning_rate)):
            raise ParameterError("learning_rate", f"learning_rate must be a positive number, got {self.learning_rate}")
        if self.order not in _ORDERS:
            raise ParameterError("order", f"unknown epoch order {self.order!r} (known: {', '.join(_ORDERS)})")

    # -- fitting -------------------------------------------------------------
    def fit(self, X: np.ndarray, y: None = None) -> "Infomax":
        """Initialise the weights, learn the standardisation from X, train on X (route order)."""
        self._check_params()
        X = as_matrix(X)
        if len(X) == 0:
            raise InputError("cannot fit an Infomax memory on no vectors (the selection is empty)")
        X = X.astype(np.float64)
        if not np.isfinite(X).all():
            raise InputError("the training vectors contain NaN or infinite values")
        self.n_features_in_ = X.shape[1]
        if self.standardize:
            self.offset_ = float(X.mean())
            sd = float(X.std())
            self.scale_ = sd if sd > 0 else 1.0
        else:
            self.offset_, self.scale_ = 0.0, 1.0
        self.weights_ = infomax_init_weights(self.n_novelty, self.n_features_in_, self.random_state)
        self.n_samples_seen_ = 0
        self._train(self._standardized(X))
        return self

    def partial_fit(self, X: np.ndarray, y: None = None) -> "Infomax":
        """Train further on X with the current weights and standardisation (fits if unfitted)."""
        if not self.is_fitted:
            return self.fit(X)
        self._check_params()
        X = self._check_X(X).astype(np.float64)
        if not np.isfinite(X).all():
            raise InputError("the training vectors contain NaN or infinite values")
        self._train(self._standardized(X))
        return self

    def _standardized(self, X: np.ndarray) -> np.ndarray:
        return (np.asarray(X, dtype=np.float64) - self.offset_) / self.scale_

    def _train(self, Xs: np.ndarray) -> None:
        Xs = np.ascontiguousarray(Xs, dtype=np.float64)
        M = self.n_novelty
        a = self.learning_rate / M
        # BLAS on the Fortran view of W (N, M) works in place without copies. W is kept as
        # s * V: the (1 + a) W term of eq. 4 becomes a scalar, leaving one rank-1 update (dger)
        # and two matrix-vector products (dgemv) per step.
        VT = np.asfortranarray(self.weights_.T)
        dgemv, dger, dnrm2 = _blas.dgemv, _blas.dger, _blas.dnrm2
        tanh = np.tanh
        g = np.empty(M)
        if self.order == "sample":
            schedule = ((i, e) for i in range(len(Xs)) for e in range(self.epochs))
        else:
            schedule = ((i, e) for e in range(self.epochs) for i in range(len(Xs)))
        s = 1.0
        last = -1
        # One BLAS thread: these products are far too small to gain from threads, and the
        # hand-off costs several times the work itself.
        with one_blas_thread(), np.errstate(over="ignore", invalid="ignore"):
            for i, e in schedule:
                x = Xs[i]
                h = dgemv(s, VT, x, trans=1)  # h = W x
                tanh(h, out=g)
                g += h  # y + h
                r = dgemv(s, VT, h)  # hᵀW
                s *= 1.0 + a
                VT = dger(-a / s, r, g, a=VT, overwrite_a=1)
                if not math.isfinite(dnrm2(r)):
                    self._diverged(e, i)
                if s > 1e50 or (i != last and s != 1.0):
                    # Fold the scalar back in (per sample, or when large) so that it stays near 1.
                    VT *= s
                    s = 1.0
                last = i
        VT *= s
        if not np.isfinite(VT).all():
            self._diverged(self.epochs - 1, len(Xs) - 1)
        self.weights_ = np.ascontiguousarray(VT.T)
        self.n_samples_seen_ += len(Xs)

    def _diverged(self, epoch: int, sample: int) -> None:
        del self.weights_
        raise ParameterError(
            "learning_rate",
            f"Infomax weights diverged at epoch {epoch + 1} (training vector {sample + 1}): "
            f"lower learning_rate (now {self.learning_rate:g})"
        )

    # -- scoring -------------------------------------------------------------
    def decision_inputs(self, X: np.ndarray) -> np.ndarray:
        """Novelty-unit inputs h = W x (n, M) for the standardised rows of X."""
        X = self._check_X(X)
        return self._standardized(X) @ self.weights_.T

    def score_samples(self, X: np.ndarray) -> np.ndarray:
        """Familiarity d(x) = −Σ_i |h_i| of every row of X (n,), higher = more familiar."""
        X = self._check_X(X)
        out = np.empty(len(X))
        step = max(1, (1 << 22) // max(1, self.n_novelty))
        WT = self.weights_.T
        for a in range(0, len(X), step):
            H = self._standardized(X[a : a + step]) @ WT
            out[a : a + len(H)] = -np.abs(H).sum(axis=1)
        return out

    # -- persistence ---------------------------------------------------------
    def _arrays(self) -> dict[str, np.ndarray]:
        return {
            "weights": self.weights_,
            "standardization": np.array([self.offset_, self.scale_]),
            "n_samples_seen": np.array(self.n_samples_seen_),
        }

    @classmethod
    def _from_arrays(cls, params: dict, arrays: dict[str, np.ndarray], representation) -> "Infomax":
        mem = cls(**params, representation=representation)
        W = np.asarray(arrays["weights"], dtype=np.float64)
        if W.ndim != 2 or W.shape[0] != mem.n_novelty:
            raise ValueError(f"weights of shape {W.shape} do not match n_novelty={mem.n_novelty}")
        mem.weights_ = np.ascontiguousarray(W)
        mem.n_features_in_ = W.shape[1]
        mem.offset_, mem.scale_ = (float(v) for v in np.asarray(arrays["standardization"]).ravel()[:2])
        mem.n_samples_seen_ = int(arrays["n_samples_seen"])
        if not mem.scale_ > 0:
            raise ValueError(f"standardization scale {mem.scale_} is not positive")
        return mem
