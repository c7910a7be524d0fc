"""Infomax familiarity network (Lulham et al. 2011; Baddeley et al. 2012; thesis eqs. 2–4, ch. 5).

M novelty units over N inputs, weights W (M, N)::

    h = W x,  y = tanh(h)                                   (eq. 3)
    ΔW = (η / M) (W − (y + h)(hᵀ W))                         (eq. 4, Lee, Girolami & Sejnowski 1999)
    d(x) = −Σ_i |h_i|                                       (eq. 2; higher = more familiar)

Initialisation (``init``), both from the same draw W ~ U(−0.5, 0.5):

- ``"thesis"`` (thesis ch. 5): normalised so that the per-unit weight sums
  s_i = Σ_j w_ij have mean 0 and standard deviation 1 over the M units:
  ``W ← (W − mean(s)/N) / sd(s)`` (sd with n − 1, as MATLAB's ``std``) — a
  shift of every weight by the same amount followed by one scale, which maps
  s_i to (s_i − mean(s)) / sd(s). Each weight then has s.d. ≈ 1/√N.
- ``"baddeley"`` (Baddeley et al.'s MATLAB ``infomax_init2``; BoB robotics
  normalises the same way, per input): each unit's N weights are z-scored on
  their own, ``w_i ← (w_i − mean(w_i)) / sd(w_i)`` (population sd, MATLAB
  ``std(w, 1, 2)``), so each weight has s.d. 1 — √N times the thesis's, and
  h = Wx √N times larger. (Baddeley's code draws from N(0, 1); after the
  z-score only the shape of the distribution differs.)

Epochs (thesis ch. 5: "how many sequential times the weight is updated for each
training sequence"): by default each training vector is presented ``epochs``
times in a row before the next one (``order="sample"``), in training (route)
order; ``order="cycle"`` instead loops over the whole set ``epochs`` times.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from famcli.infra.blas import blas_threads_for, one_blas_thread, one_blas_thread_for_calls
from famcli.infra.errors import InputError, ParameterError
from famcli.memory.base import Memory, check_vectors

__all__ = ["Infomax", "infomax_init_weights", "infomax_update", "INFOMAX_INITS", "MATRIX_DFT_MAX_WIDTH_PX"]

_ORDERS = ("sample", "cycle")

#: Rotation scans of panoramas up to this many columns wide do their DFTs as real matrix products
#: (:meth:`Infomax.score_rotations`); wider ones use FFTs (measured faster from about this width up).
MATRIX_DFT_MAX_WIDTH_PX = 64

#: Unit inputs (views × rotations × units, float32) computed at once by the matrix path (16 MB; blocks that
#: stay in cache measured slower: the per-product cost dominates at these sizes).
_DFT_BLOCK_VALUES = 1 << 22


#: The initialisations :func:`infomax_init_weights` knows (module docstring).
INFOMAX_INITS = ("thesis", "baddeley")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def infomax_init_weights(n_novelty: int, n_features: int, random_state: int | np.random.Generator | None = 0,
                         init: str = "thesis") -> np.ndarray:
    """Initial weights (M, N) float64 drawn from U(−0.5, 0.5), then normalised by ``init``.

    ``"thesis"``: the per-unit sums Σ_j w_ij get mean 0 and s.d. 1 over the M units (with a single
    unit, M = 1, the s.d. is undefined and only the mean is removed). ``"baddeley"``: each unit's
    weights get mean 0 and (population) s.d. 1 over its N inputs (a unit of one input, N = 1, or of
    equal weights keeps s.d. 0: only its mean is removed).
    """
    if init not in INFOMAX_INITS:
        raise ParameterError("init", f"unknown Infomax initialisation {init!r} (known: {', '.join(INFOMAX_INITS)})")
    rng = np.random.default_rng(random_state)
    W = rng.uniform(-0.5, 0.5, size=(n_novelty, n_features))
    if init == "baddeley":
        W -= W.mean(axis=1, keepdims=True)
        sd = W.std(axis=1, keepdims=True)
        return W / np.where(sd > 0, sd, 1.0)
    s = W.sum(axis=1)
    W -= s.mean() / n_features
    if n_novelty > 1:
        W /= s.std(ddof=1)
    return W


def check_weights_memory(n_novelty: int, n_features: int) -> None:
    """Refuse weights (M, N) that do not fit in the memory available (famcli.infra.limits): M units of N inputs.

    Training holds the float64 weights twice (W and its Fortran-ordered working copy).
    """
    from famcli.infra.limits import check_memory

    check_memory(2 * 8 * float(n_novelty) * float(n_features), f"an Infomax memory of {n_novelty:,} units over "
                 f"{n_features:,} inputs", param="n_novelty", advice="choose fewer units (`n_novelty`) or shorter vectors")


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
        earlier stay valid. False: vectors are used as they are (the thesis
        mentions no standardisation).
    init : {"thesis", "baddeley"}, default "thesis"
        Weight initialisation (module docstring): the thesis's per-unit sums
        of mean 0 and s.d. 1 over the units, or Baddeley et al.'s per-unit
        z-score (weights √N times larger).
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
    param_names = ("n_novelty", "epochs", "learning_rate", "standardize", "order", "random_state", "init")
    param_checks = {
        "n_novelty": (lambda v: _is_int(v) and v >= 1, "a whole number of units, at least 1"),
        "epochs": (lambda v: _is_int(v) and v >= 1, "a whole number of epochs, at least 1"),
        "learning_rate": (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                          and v > 0, "a positive number"),
        "standardize": (lambda v: isinstance(v, bool), "true or false"),
        "order": (lambda v: v in _ORDERS, f"one of {', '.join(_ORDERS)}"),
        "random_state": (lambda v: v is None or _is_int(v), "a whole number (or null)"),
        "init": (lambda v: v in INFOMAX_INITS, f"one of {', '.join(INFOMAX_INITS)}"),
    }

    def __init__(
        self,
        n_novelty: int = 200,
        epochs: int = 500,
        learning_rate: float = 1e-3,
        standardize: bool = True,
        order: str = "sample",
        random_state: int | None = 0,
        representation: dict[str, Any] | None = None,
        init: str = "thesis",
    ):
        super().__init__(representation)
        # Recorded as given; fit checks them (scikit-learn's convention: clone and set_params never fail).
        self.n_novelty = n_novelty
        self.epochs = epochs
        self.learning_rate = learning_rate
        self.standardize = standardize
        self.order = order
        self.random_state = random_state
        self.init = init

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "weights_")

    def _check_params(self) -> None:
        for name in ("n_novelty", "epochs"):
            value = getattr(self, name)
            if not isinstance(value, numbers.Integral) or isinstance(value, bool):
                raise ParameterError(name, f"{name} must be a whole number, got {value!r}")
        if not isinstance(self.learning_rate, numbers.Real) or isinstance(self.learning_rate, bool):
            raise ParameterError("learning_rate", f"learning_rate must be a positive number, got {self.learning_rate!r}")
        if not isinstance(self.standardize, (bool, np.bool_)):
            raise ParameterError("standardize", f"standardize must be True or False, got {self.standardize!r}")
        if self.random_state is not None and (not isinstance(self.random_state, numbers.Integral)
                                              or isinstance(self.random_state, bool)):
            raise ParameterError("random_state", f"random_state must be a whole number or None, got {self.random_state!r}")
        if self.n_novelty < 1:
            raise ParameterError("n_novelty", f"n_novelty (novelty units) must be at least 1, got {self.n_novelty}")
        if self.epochs < 1:
            raise ParameterError("epochs", f"epochs must be at least 1, got {self.epochs}")
        if not (self.learning_rate > 0 and math.isfinite(self.learning_rate)):
            raise ParameterError("learning_rate", f"learning_rate must be a positive number, got {self.learning_rate}")
        if self.order not in _ORDERS:
            raise ParameterError("order", f"unknown epoch order {self.order!r} (known: {', '.join(_ORDERS)})")
        if self.init not in INFOMAX_INITS:
            raise ParameterError("init", f"unknown Infomax initialisation {self.init!r} "
                                         f"(known: {', '.join(INFOMAX_INITS)})")

    # -- fitting -------------------------------------------------------------
    def fit(self, X: np.ndarray, y: None = None) -> "Infomax":
        """Initialise the weights, learn the standardisation from X, train on X (route order)."""
        self._check_params()
        X = check_vectors(X)
        if len(X) == 0:
            raise ParameterError("X", "cannot fit an Infomax memory on no vectors (the selection is empty)")
        check_weights_memory(self.n_novelty, X.shape[1])
        X = X.astype(np.float64)
        self.n_features_in_ = X.shape[1]
        if self.standardize:
            self.offset_ = float(X.mean())
            sd = float(X.std())
            self.scale_ = sd if sd > 0 else 1.0
        else:
            self.offset_, self.scale_ = 0.0, 1.0
        self.weights_ = infomax_init_weights(self.n_novelty, self.n_features_in_, self.random_state, self.init)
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
        from scipy.linalg import blas as _blas  # here, not at import: scipy costs every command 0.2 s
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
        # Small products on one BLAS thread, as the perfect memory's (famcli/infra/blas.py).
        with blas_threads_for(len(X) * self.n_features_in_ * self.n_novelty):
            for a in range(0, len(X), step):
                H = self._standardized(X[a : a + step]) @ WT
                out[a : a + len(H)] = -np.abs(H).sum(axis=1)
        return out

    def score_rotations(self, X: np.ndarray, width_px: int) -> np.ndarray:
        """Familiarity of every column rotation of every row of X, read as (h, w) panoramas.

        Parameters
        ----------
        X : ndarray (n, h·w)
            Unwrapped panoramas, flattened row-major (as the raw representation
            encodes them); columns span 360°.
        width_px : int
            w, the panorama's width in columns.

        Returns
        -------
        ndarray (n, w) float64
            ``F[j, k]`` = ``score_samples`` of ``np.roll(X[j].reshape(h, w), k, axis=1)``.

        Notes
        -----
        The unit inputs of all rotations, ``H[m, k] = Σ_{r,c} W[m, r, c] ·
        x[r, (c − k) mod w]``, are a circular cross-correlation along the
        columns summed over rows (as the SSD scan of
        :class:`famcli.memory.rotation.RotationScanner`): with the weights'
        row spectra kept, a scan is a transform of the view's rows, one
        product per frequency (views × h by h × M) and an inverse transform
        per unit — ``(w/2 + 1)·h·M`` complex multiply-adds per view instead of
        the ``w²·h·M`` of a gather of all rotations times W. Widths up to
        :data:`MATRIX_DFT_MAX_WIDTH_PX` do the transforms as products with
        cached real DFT matrices (three float32 BLAS products, no FFT plan or
        complex temporaries: the fixed cost of small views); wider views use
        real FFTs. Both paths are measured in ``famcli/bench/bench_memory.py``.
        Float32 throughout (relative error ~1e-7 of the float64 ``score_samples``).
        """
        X = self._check_X(X)
        w = int(width_px)
        N, M = self.n_features_in_, self.n_novelty
        if w < 1 or N % w:
            raise ParameterError("width_px", f"width_px {width_px} does not divide the {N} values of a view")
        h = N // w
        if w <= MATRIX_DFT_MAX_WIDTH_PX:
            return self._scan_dft_matrices(X, h, w)
        return self._scan_fft(X, h, w)

    def _rotation_cache(self, key: tuple, build) -> tuple:
        """The scan operators for ``key``, kept until the weights change (fit and partial_fit replace them)."""
        cache = getattr(self, "_rot_cache", None)
        if cache is None or cache[0] is not self.weights_ or cache[1] != key:
            cache = self._rot_cache = (self.weights_, key, build())
        return cache[2]

    def _standardized32(self, X: np.ndarray) -> np.ndarray:
        Xs = np.subtract(X, np.float32(self.offset_), dtype=np.float32)
        if self.scale_ != 1.0:
            Xs *= np.float32(1.0 / self.scale_)
        return Xs

    def _scan_fft(self, X: np.ndarray, h: int, w: int) -> np.ndarray:
        import scipy.fft
        M = self.n_novelty

        def spectra():  # the weights' row spectra (f, h, M)
            spec = scipy.fft.rfft(self.weights_.reshape(M, h, w).astype(np.float32), axis=2)  # (M, h, f)
            return np.ascontiguousarray(spec.transpose(2, 1, 0))

        spec = self._rotation_cache(("fft", h, w), spectra)
        out = np.empty((len(X), w))
        step = max(1, (1 << 22) // (M * w))  # views per block: their unit inputs stay ~16 MB
        with blas_threads_for(len(X) * spec.shape[0] * M * h * 4):
            for a in range(0, len(X), step):
                Xs = self._standardized32(X[a : a + step]).reshape(-1, h, w)
                Xf = np.conj(scipy.fft.rfft(Xs, axis=2)).transpose(2, 0, 1)  # (f, b, h)
                # (f, b, M) products, inverse FFT over f: (w, b, M), the units last for the sum.
                H = scipy.fft.irfft(np.matmul(Xf, spec), n=w, axis=0)
                np.abs(H, out=H)
                out[a : a + len(Xs)] = -H.sum(axis=2, dtype=np.float64).T
        return out

    def _scan_dft_matrices(self, X: np.ndarray, h: int, w: int) -> np.ndarray:
        """:meth:`score_rotations` with the DFTs as real matrix products (small widths).

        With ``A = conj(rfft(x))`` per row (real and imaginary parts side by
        side, ``x @ D``), the unit inputs' spectrum at frequency j is
        ``P_j = A_j Ŵ_j`` as one real product of (b, 2h) by (2h, 2M) blocks
        ``[[Re Ŵ, Im Ŵ], [−Im Ŵ, Re Ŵ]]``, and the inverse real DFT is one
        product with the (w, 2f) matrix of ``irfft`` of unit spectra. D, the
        blocks and that matrix are built from ``scipy.fft`` itself (the
        transforms of unit impulses), so the sign and scaling conventions are
        the FFT path's.
        """
        import scipy.fft
        M, f = self.n_novelty, w // 2 + 1

        def operators():
            D = scipy.fft.rfft(np.eye(w), axis=1)  # row c: rfft of an impulse at column c, (w, f)
            D = np.concatenate([D.real, -D.imag], axis=1)  # x @ D = [Re, Im] of conj(rfft(x)), (w, 2f)
            Wf = scipy.fft.rfft(self.weights_.reshape(M, h, w), axis=2).transpose(2, 1, 0)  # (f, h, M)
            B = np.empty((f, 2, 2, h, M))  # [frequency, output Re/Im, input Re/Im, row, unit]
            B[:, 0, 0], B[:, 0, 1] = Wf.real, -Wf.imag
            B[:, 1, 0], B[:, 1, 1] = Wf.imag, Wf.real
            unit = np.zeros((2 * f, f), complex)
            unit[0::2] = np.eye(f)
            unit[1::2] = 1j * np.eye(f)
            G = scipy.fft.irfft(unit, n=w, axis=1).T  # (w, 2f): column 2j + part, as the products' rows
            return (D.astype(np.float32), np.ascontiguousarray(B.reshape(f, 2, 2 * h, M), dtype=np.float32),
                    np.ascontiguousarray(G, dtype=np.float32), np.ones(M, dtype=np.float32))

        D, B, G, ones = self._rotation_cache(("dft", h, w), operators)
        n = len(X)
        out = np.empty((n, w))
        step = max(1, _DFT_BLOCK_VALUES // (w * M))  # views per block: their unit inputs stay ~16 MB
        b = min(n, step)
        # Every product is below famcli's SMALL_PRODUCT (one block): one BLAS thread, unless BLAS uses one anyway.
        with one_blas_thread_for_calls(max(b * 2 * h * 2 * M, w * 2 * f * b * M)):
            for a in range(0, n, step):
                Xs = self._standardized32(X[a : a + step])
                b = len(Xs)
                A = (Xs.reshape(b * h, w) @ D).reshape(b, h, 2, f).transpose(3, 0, 2, 1)  # (f, b, Re/Im, h)
                P = np.matmul(np.ascontiguousarray(A).reshape(f, 1, b, 2 * h), B)  # (f, Re/Im, b, M)
                H = G @ P.reshape(2 * f, b * M)  # (w, b·M): unit inputs of every rotation of every view
                np.abs(H, out=H)
                # Σ_m |H| as a matrix-vector product (BLAS: 3× np.add.reduce over the units here).
                out[a : a + b] = -(H.reshape(w * b, M) @ ones).reshape(w, b).T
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
        if mem.init not in INFOMAX_INITS:  # files from before init was recorded are "thesis" (the default)
            raise ValueError(f"params.init {mem.init!r} is not an Infomax initialisation ({', '.join(INFOMAX_INITS)})")
        if not isinstance(mem.standardize, bool) or not isinstance(params.get("standardize", True), bool):
            raise ValueError(f"params.standardize {params.get('standardize')!r} is not true or false")
        W = np.asarray(arrays["weights"], dtype=np.float64)
        if W.ndim != 2 or W.shape[0] != mem.n_novelty:
            raise ValueError(f"weights of shape {W.shape} do not match n_novelty={mem.n_novelty}")
        mem.weights_ = np.ascontiguousarray(W)
        mem.n_features_in_ = W.shape[1]
        mem.offset_, mem.scale_ = (float(v) for v in np.asarray(arrays["standardization"]).ravel()[:2])
        mem.n_samples_seen_ = int(arrays["n_samples_seen"])
        if mem.n_samples_seen_ < 1:
            raise ValueError(f"it has learned no views (n_samples_seen {mem.n_samples_seen_})")
        if not mem.scale_ > 0:
            raise ValueError(f"standardization scale {mem.scale_} is not positive")
        return mem
