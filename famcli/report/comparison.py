"""famcli beside the thesis, one row per number: ``metric | thesis | famcli (95 % CI) | agrees?``.

The confidence interval is a percentile bootstrap over places: the places are resampled with
replacement ``n_resamples`` times (seeded), the statistic (mean, or sample s.d. as MATLAB's
``std``) is recomputed on every resample, and the 2.5 % and 97.5 % quantiles of those values
bound the interval (Efron & Tibshirani 1993, ch. 13).

**Agreement rule.** famcli agrees with a thesis number when the thesis's value, widened by half
a unit in its last printed digit (its own rounding: "0.57" stands for [0.565, 0.575]), overlaps
famcli's 95 % interval. The rule takes famcli's sampling over places into account, not the
thesis's (its per-place values are not published), so it is strict: a thesis number that is
itself a mean over 25 places can fall outside an interval that the thesis's own spread covers.
A number with no interval (a count from one map, Table II) agrees only when equal.

**Precision.** A value is printed to the decimal of its interval's half-width's leading digit (a
BoA of 37.26 with the interval 33.1–41.4 prints as 37 (33–41)); no more digits than the places
support.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from famcli.infra.errors import ParameterError

__all__ = ["bootstrap_ci", "STATISTICS", "Comparison", "printed_tolerance", "decimals_for", "comparison_rows",
           "COMPARISON_HEADER"]

#: Header of every comparison table.
COMPARISON_HEADER = ("metric", "thesis", "famcli (95 % CI)", "agrees?")

#: Statistics over places, by name: the mean and the sample standard deviation (n − 1).
STATISTICS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "mean": lambda a: np.mean(a, axis=-1),
    "std": lambda a: np.std(a, axis=-1, ddof=1),
}


def bootstrap_ci(values: Sequence[float], statistic: str = "mean", n_resamples: int = 2000, seed: int = 0,
                 level: float = 0.95) -> tuple[float, float, float]:
    """Statistic of ``values`` and its percentile-bootstrap interval over them.

    Parameters
    ----------
    values : sequence of float
        One value per place.
    statistic : {'mean', 'std'}
        ``std`` is the sample s.d. (n − 1), as the thesis's tables (MATLAB ``std``).
    n_resamples : int
        Bootstrap resamples (each of ``len(values)`` places drawn with replacement).
    seed : int
        Seeds the resampling: the same inputs give the same interval.
    level : float
        Coverage of the interval (0.95: the 2.5 % and 97.5 % quantiles).

    Returns
    -------
    (value, low, high) : tuple of float
        The statistic on all places and the interval's bounds (``inverted_cdf`` quantiles: each
        bound is one of the resampled statistics).

    Raises
    ------
    ParameterError
        Fewer than 2 values for ``std``, no values, or an unknown statistic.
    """
    a = np.asarray(values, dtype=float).ravel()
    if statistic not in STATISTICS:
        raise ParameterError("statistic", f"statistic must be one of {', '.join(STATISTICS)}, got {statistic!r}")
    if a.size == 0 or (statistic == "std" and a.size < 2):
        raise ParameterError("values", f"a bootstrap of the {statistic} needs at least {1 if statistic == 'mean' else 2} "
                                       f"values, got {a.size}")
    if not 0 < level < 1 or n_resamples < 1:
        raise ParameterError("level", f"level must lie in (0, 1) and n_resamples be ≥ 1, got {level}, {n_resamples}")
    f = STATISTICS[statistic]
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(int(n_resamples), a.size))
    boot = f(a[idx])
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha], method="inverted_cdf")
    return float(f(a)), float(lo), float(hi)


def printed_tolerance(printed: str) -> float:
    """Half a unit in the last printed digit of a number as the thesis prints it ("0.076" → 0.0005; "6.90%" → 0.005)."""
    text = printed.strip().rstrip("%").strip()
    float(text)  # a ValueError for anything that is not a number
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0 ** (-decimals)


def decimals_for(half_width: float, significant: int = 3, value: float | None = None) -> int:
    """Decimals the data support: those of the leading digit of the interval's half-width.

    A zero (or unknown) half-width falls back to ``significant`` significant digits of ``value``.
    """
    if half_width > 0 and math.isfinite(half_width):
        return max(0, -math.floor(math.log10(half_width)))
    if value is None or value == 0 or not math.isfinite(value):
        return 0
    return max(0, significant - 1 - math.floor(math.log10(abs(value))))


@dataclass
class Comparison:
    """One thesis number beside famcli's.

    ``low``/``high`` are None for a number with no interval (a count from one map).
    """

    metric: str
    thesis: str
    value: float
    low: float | None = None
    high: float | None = None
    unit: str = ""

    @property
    def thesis_value(self) -> float:
        return float(self.thesis.strip().rstrip("%"))

    @property
    def agrees(self) -> bool:
        """The rule of this module's docstring."""
        t, tol = self.thesis_value, printed_tolerance(self.thesis)
        if self.low is None or self.high is None:
            return abs(self.value - t) <= tol
        return self.low - tol <= t <= self.high + tol

    def famcli_text(self) -> str:
        if self.low is None or self.high is None:
            return f"{self.value:g}{self.unit} (one map)"
        d = decimals_for((self.high - self.low) / 2, value=self.value)
        return f"{self.value:.{d}f}{self.unit} ({self.low:.{d}f}–{self.high:.{d}f})"

    def row(self) -> tuple[str, str, str, str]:
        return (self.metric, self.thesis, self.famcli_text(), "yes" if self.agrees else "no")


def comparison_rows(comparisons: Sequence[Comparison]) -> list[tuple[str, str, str, str]]:
    """The rows of a comparison table, in order (header :data:`COMPARISON_HEADER`)."""
    return [c.row() for c in comparisons]
