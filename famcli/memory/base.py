"""The Memory interface (DESIGN §4), shaped like scikit-learn's novelty detectors.

``fit(X)`` stores/learns a route's vectors; ``score_samples(X)`` gives familiarity,
higher = more familiar. A memory records the parameters of the representation
that produced its vectors (``representation``) and refuses others.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np

__all__ = ["Memory"]


class Memory(abc.ABC):
    """Familiarity memory: ``fit`` / ``partial_fit`` / ``score_samples``; ``save`` / ``load`` as .npz."""

    kind: str = ""

    def __init__(self, representation: dict[str, Any] | None = None):
        self.representation = dict(representation) if representation else None

    @abc.abstractmethod
    def fit(self, X: np.ndarray) -> "Memory":
        """Learn the vectors X (n, d) float32, replacing what was learned."""

    @abc.abstractmethod
    def partial_fit(self, X: np.ndarray) -> "Memory":
        """Learn X in addition to what was learned."""

    @abc.abstractmethod
    def score_samples(self, X: np.ndarray) -> np.ndarray:
        """Familiarity of each row of X (n,), higher = more familiar."""
