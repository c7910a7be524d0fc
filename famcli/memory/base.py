"""The Memory interface (docs/architecture.md §4), shaped like scikit-learn's novelty detectors, and memory files.

``fit(X)`` stores/learns a route's vectors; ``score_samples(X)`` gives familiarity,
higher = more familiar. A memory records the parameters of the representation
that produced its vectors (``representation``) and refuses others.

The base class owns what every kind shares: the registry of kinds (a subclass
with a ``kind`` registers itself), ``get_params`` / ``set_params`` over the
declared ``param_names``, the fitted check, and the ``.npz`` files
(:meth:`Memory.save`, :meth:`Memory.load`)::

    header        uint8 array: UTF-8 JSON {"format": "famcli-memory", "format_version": 1,
                  "kind", "params", "representation", "metadata", "n_features",
                  "famcli_version", "dependencies"}
    <arrays>      per kind: perfect → vectors (n, d) float32;
                  infomax → weights (M, N) float64, standardization [offset, scale],
                  n_samples_seen

``representation`` holds the parameters of the representation that encoded the
vectors (its ``get_params()``, e.g. a texton dictionary's sha256); ``metadata``
holds how frames were turned into vectors beyond that (crop, source dataset).
Files load with ``allow_pickle=False`` and a header checked field by field.
"""

from __future__ import annotations

import abc
import os
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from famcli.infra.atomic import atomic_file
from famcli.infra.errors import InputError, NotFittedError, ParameterError

__all__ = [
    "Memory", "check_vectors", "make_memory", "memory_kinds", "save_memory", "load_memory", "check_compatible",
    "describe_representation", "FORMAT", "FORMAT_VERSION",
]

FORMAT = "famcli-memory"
FORMAT_VERSION = 1

_REGISTRY: dict[str, type["Memory"]] = {}


class _VectorTypeError(ParameterError, TypeError):
    """X of a type no vector can be made of (a dict among the numbers, sparse data): also a TypeError, as
    check_array raises it."""


def check_vectors(X: Any, name: str = "X", one_vector_is_a_row: bool = False) -> np.ndarray:
    """``X`` checked as scikit-learn estimators check their input (:func:`sklearn.utils.check_array`).

    Two-dimensional (n, d), numeric (object arrays of numbers are converted), finite, dense, at least
    one feature; no rows is left to the caller, which says why it needs some. With
    ``one_vector_is_a_row`` a single vector (d,) is one row (scoring; ``fit`` takes matrices only, as
    scikit-learn's do). What check_array refuses is a :class:`ParameterError` (a ValueError) with its
    first line.
    """
    if type(X) is np.ndarray and X.dtype.kind in "fiu":
        # The common case without importing scikit-learn and scipy.sparse (about 1 s at every command's start):
        # what check_array returns for a 1- or 2-D numeric array with finite values is the array itself. A sum
        # that overflows, or a shape it refuses, is left to check_array, which decides and says why.
        rows = X[None] if one_vector_is_a_row and X.ndim == 1 else X
        if rows.ndim == 2 and rows.shape[1] >= 1:
            with np.errstate(over="ignore"):
                if X.dtype.kind != "f" or np.isfinite(rows.sum()):
                    return rows
    from scipy import sparse
    from sklearn.utils import check_array

    if one_vector_is_a_row and not sparse.issparse(X) and np.ndim(X) == 1:
        X = np.asarray(X)[None]
    try:
        return check_array(X, dtype="numeric", ensure_min_samples=0, input_name=name)
    except (TypeError, ValueError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise (_VectorTypeError if isinstance(exc, TypeError) else ParameterError)(name, f"{name}: {first}") from None


class Memory(abc.ABC):
    """Familiarity memory: ``fit`` / ``partial_fit`` / ``score_samples``; ``save`` / ``load`` as .npz.

    Subclasses set ``kind`` (registering the class) and ``param_names`` (the
    constructor parameters ``get_params`` reports), and implement the
    fitting, scoring and ``_arrays`` / ``_from_arrays`` persistence hooks.
    """

    kind: ClassVar[str] = ""
    param_names: ClassVar[tuple[str, ...]] = ()
    #: ``param: (check, wanted)`` for the parameters a file's header gives (``npzfile.check_header``'s schema):
    #: a header value of the wrong type is a damaged file, not a crash in the constructor.
    param_checks: ClassVar[dict[str, tuple[Any, str]]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        # famcli's own kinds register as they are defined; another package's through its entry point
        # (famcli.infra.plugins), which checks its interface and that its name is free.
        if cls.kind and cls.__module__.startswith("famcli."):
            _REGISTRY[cls.kind] = cls

    def __init__(self, representation: dict[str, Any] | None = None):
        # Stored as given (scikit-learn: __init__ only records its parameters; fit and save check them).
        self.representation = representation

    @property
    def metadata(self) -> dict[str, Any]:
        """What famcli records beside the vectors (the crop, the stored frames): not a parameter, made on use."""
        return self.__dict__.setdefault("_metadata", {})

    @metadata.setter
    def metadata(self, value: dict[str, Any]) -> None:
        self.__dict__["_metadata"] = dict(value or {})

    # -- parameters ----------------------------------------------------------
    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor parameters (without ``representation``), JSON-serialisable.

        ``deep`` is scikit-learn's argument: a memory holds no sub-estimators, so it changes
        nothing. ``representation`` is a record of how the vectors were encoded, not a
        hyper-parameter: :func:`sklearn.base.clone` gives an unfitted memory with the same
        parameters and no record (set ``representation`` on the clone to keep one).
        """
        return {name: getattr(self, name) for name in self.param_names}

    def set_params(self, **params: Any) -> "Memory":
        """Set constructor parameters, or the ``representation`` record (unknown names are a
        :class:`ParameterError`; values are checked by ``fit``); returns self."""
        for name, value in params.items():
            if name not in self.param_names and name != "representation":
                raise ParameterError(name, f"{self.kind} memories have no parameter {name!r} "
                                           f"(parameters: {', '.join(self.param_names) or 'none'})")
            setattr(self, name, value)
        return self

    # -- the estimator -------------------------------------------------------
    @property
    @abc.abstractmethod
    def is_fitted(self) -> bool:
        """Whether ``fit`` (or ``load``) has given the memory something to score against."""

    def check_fitted(self) -> None:
        """A :class:`NotFittedError` unless fitted."""
        if not self.is_fitted:
            raise NotFittedError(f"the {self.kind} memory is not fitted: call fit(X) or load(path) first")

    @abc.abstractmethod
    def fit(self, X: np.ndarray, y: None = None) -> "Memory":
        """Learn the vectors X (n, d) float32, replacing what was learned (``y`` is ignored, as scikit-learn's)."""

    @abc.abstractmethod
    def partial_fit(self, X: np.ndarray, y: None = None) -> "Memory":
        """Learn X in addition to what was learned (``y`` is ignored)."""

    @abc.abstractmethod
    def score_samples(self, X: np.ndarray) -> np.ndarray:
        """Familiarity of each row of X (n,), higher = more familiar."""

    def __sklearn_tags__(self):
        """scikit-learn's estimator tags (needed by its meta-estimators): an unsupervised novelty model."""
        from sklearn.utils import Tags, TargetTags

        return Tags(estimator_type=None, target_tags=TargetTags(required=False), requires_fit=True)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in self.get_params().items())})"

    def _check_X(self, X: np.ndarray) -> np.ndarray:
        """X as a matrix of this memory's input length (the memory must be fitted)."""
        self.check_fitted()
        X = check_vectors(X, one_vector_is_a_row=True)
        if X.shape[1] != self.n_features_in_:
            article = "an" if self.kind[:1] in "aeiou" else "a"
            # scikit-learn's words first (its checks look for them), then what to do about it
            raise ParameterError("X", f"X has {X.shape[1]} features, but {type(self).__name__} is expecting "
                                      f"{self.n_features_in_} features as input: vectors of length {X.shape[1]} cannot "
                                      f"be scored by {article} {self.kind} memory of vectors of length "
                                      f"{self.n_features_in_} (encode the views with the memory's representation)")
        return X

    # -- persistence ---------------------------------------------------------
    @abc.abstractmethod
    def _arrays(self) -> dict[str, np.ndarray]:
        """The fitted state as named arrays (written beside the header)."""

    @classmethod
    @abc.abstractmethod
    def _from_arrays(cls, params: dict, arrays: dict[str, np.ndarray], representation) -> "Memory":
        """A fitted memory from its parameters and arrays; ``KeyError``/``ValueError`` when they do not fit."""

    def header(self) -> dict[str, Any]:
        """The JSON header stored with the arrays."""
        from famcli.infra.npzfile import provenance_fields
        from famcli.infra.provenance import jsonable

        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "kind": self.kind,
            "params": jsonable(self.get_params()),
            "representation": jsonable(self.representation),
            "metadata": jsonable(self.metadata or {}),
            "n_features": int(self.n_features_in_),
            **provenance_fields(),
        }

    def save(self, path: os.PathLike | str, overwrite: bool = False) -> Path:
        """Write the fitted memory to ``path`` (.npz, no pickle), atomically.

        Raises
        ------
        NotFittedError
            Nothing to save yet.
        OutputExistsError
            ``path`` exists and not ``overwrite``.
        """
        from famcli.infra.npzfile import header_bytes

        self.check_fitted()
        path = Path(path)
        blob = header_bytes(self.header())
        arrays = self._arrays()
        with atomic_file(path, overwrite=overwrite) as tmp:
            with open(tmp, "wb") as fh:  # a file object: np.savez must not append another ".npz"
                np.savez(fh, header=blob, **arrays)
        return path

    @classmethod
    def load(cls, path: os.PathLike | str) -> "Memory":
        """Read a memory file written by :meth:`save`; on a subclass, another kind is an :class:`InputError`."""
        from famcli.infra.npzfile import check_header, is_count, is_mapping, is_optional_mapping, is_string, read_npz

        kinds = _kinds()
        header, arrays = read_npz(path, FORMAT, FORMAT_VERSION)
        check_header(path, header, {
            "kind": (lambda v: is_string(v) and v in kinds, f"a memory kind ({', '.join(sorted(kinds))})"),
            "params": (is_mapping, "a mapping of memory parameters"),
            "representation": (is_optional_mapping, "a mapping of representation parameters (or null)"),
            "metadata": (is_mapping, "a mapping"),
            "n_features": (lambda v: is_count(v) and v > 0, "a positive whole number"),
        })
        kind = header["kind"]
        klass = kinds[kind]
        unknown = sorted(set(header["params"]) - set(klass.param_names))
        if unknown:
            raise InputError(f"{path}: header field params has unknown {kind} parameter(s) {', '.join(unknown)}")
        check_header(path, {f"params.{k}": v for k, v in header["params"].items()},
                     {f"params.{k}": check for k, check in klass.param_checks.items() if k in header["params"]})
        _check_metadata(path, header["metadata"])
        try:
            mem = klass._from_arrays(header["params"], arrays, header["representation"])
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            reason = f"array {exc} is missing" if isinstance(exc, KeyError) else str(exc)
            raise InputError(f"{path} is a damaged {kind} memory: {reason}") from None
        except InputError as exc:  # the kind's own fit refused the stored arrays (no views, …)
            raise InputError(f"{path} is a damaged {kind} memory: {exc}") from None
        if mem.n_features_in_ != header["n_features"]:
            raise InputError(f"{path} is a damaged {kind} memory: {mem.n_features_in_} features stored, "
                             f"header field n_features says {header['n_features']}")
        frames, n_stored = header["metadata"].get("stored_frames") or {}, getattr(mem, "n_stored", None)
        for field in ("file", "index"):
            listed = len(frames.get(field) or [])
            if n_stored is not None and listed not in (0, n_stored):
                raise InputError(f"{path} is a damaged {kind} memory: header field metadata.stored_frames.{field} "
                                 f"lists {listed} frames for {n_stored} stored views")
        mem.metadata = header["metadata"]
        if cls is not Memory and not isinstance(mem, cls):
            raise InputError(f"{path} holds a {mem.kind} memory, not a {cls.kind} one")
        return mem


def _is_size(v: Any) -> bool:
    from famcli.infra.limits import MAX_FRAME_PIXELS
    from famcli.infra.npzfile import is_count

    return (isinstance(v, list) and len(v) == 2 and all(is_count(x) and x > 0 for x in v)
            and v[0] * v[1] <= MAX_FRAME_PIXELS)


def _is_frames(v: Any) -> bool:
    from famcli.infra.npzfile import is_number

    if not isinstance(v, dict):
        return False
    files, index = v.get("file", []), v.get("index", [])
    return (isinstance(files, list) and all(isinstance(f, str) for f in files) and isinstance(index, list)
            and all(i is None or is_number(i) for i in index))


def _check_metadata(path, metadata: dict) -> None:
    """The metadata fields famcli reads back (``image_size``, ``stored_frames``, ``crop``) must have their types."""
    from famcli.infra.limits import MAX_FRAME_PIXELS
    from famcli.infra.npzfile import check_header, is_number

    schema = {
        "metadata.image_size": (_is_size, f"[width, height] in whole pixels (at most {MAX_FRAME_PIXELS:,} pixels)"),
        "metadata.stored_frames": (_is_frames, "a mapping of file names and frame numbers"),
        "metadata.crop": (lambda v: v is None or isinstance(v, str) or
                          (isinstance(v, list) and len(v) == 2 and all(is_number(x) for x in v)),
                          "null, a crop name or [x0, x1]"),
        "metadata.dataset": (lambda v: v is None or isinstance(v, str), "a dataset name"),
    }
    given = {f"metadata.{k}": v for k, v in metadata.items()}
    check_header(path, given, {k: c for k, c in schema.items() if k in given})


def _kinds() -> dict[str, type[Memory]]:
    """The built-in kinds (importing famcli.memory registers them) and the plugins of ``famcli.memories``."""
    import famcli.memory  # noqa: F401
    from famcli.infra.plugins import MEMORIES, check_plugin_class, load_plugins

    load_plugins(MEMORIES, lambda name, obj: check_plugin_class(name, obj, Memory, "kind", _REGISTRY))
    return dict(_REGISTRY)


def memory_kinds() -> list[str]:
    """Names of the memory kinds (``perfect``, ``infomax``)."""
    return sorted(_kinds())


def make_memory(kind: str, **params: Any) -> Memory:
    """Build a memory by kind; unknown kinds list the known ones."""
    kinds = _kinds()
    if kind not in kinds:
        raise ParameterError("memory", f"unknown memory kind {kind!r} (known: {', '.join(sorted(kinds))})")
    return kinds[kind](**params)


def save_memory(memory: Memory, path: os.PathLike | str, overwrite: bool = False) -> Path:
    """Write a fitted memory to ``path`` (.npz), atomically (see :meth:`Memory.save`)."""
    return memory.save(path, overwrite=overwrite)


def load_memory(path: os.PathLike | str) -> Memory:
    """Read a memory of any kind written by :func:`save_memory` (see :meth:`Memory.load`)."""
    return Memory.load(path)


def describe_representation(params: dict | None) -> str:
    """A short label of representation parameters, e.g. ``raw(size=[16, 12])``."""
    if not params:
        return "an unrecorded representation"
    rest = ", ".join(f"{k}={v}" for k, v in sorted(params.items()) if k != "name")
    return f"{params.get('name', '?')}({rest})"


def check_compatible(memory: Memory, representation_params: dict | None, n_features: int | None = None) -> None:
    """Refuse to score vectors encoded differently from the memory's.

    Parameters
    ----------
    memory : Memory
    representation_params : dict
        ``get_params()`` of the representation the views were encoded with.
    n_features : int, optional
        Length of the vectors to be scored.

    Raises
    ------
    InputError
        Naming both representations (or both lengths).
    """
    from famcli.infra.provenance import jsonable

    mine = jsonable(memory.representation) if memory.representation else None
    theirs = jsonable(representation_params) if representation_params else None
    if mine is not None and theirs is not None and mine != theirs:
        raise InputError(
            f"the memory was built from {describe_representation(mine)} vectors, but the views are encoded as "
            f"{describe_representation(theirs)}; encode them the same way"
        )
    if n_features is not None and memory.is_fitted and n_features != memory.n_features_in_:
        raise InputError(
            f"the memory holds vectors of length {memory.n_features_in_} "
            f"({describe_representation(mine)}), the views have length {n_features}"
        )
