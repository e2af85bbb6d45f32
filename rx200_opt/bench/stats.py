"""Medians and ratios of medians with bootstrap 95 % confidence intervals (scipy.stats.bootstrap).

The resampling is seeded, so a table is the same each time it is made from the same records.
Runs are resampled as independent draws (problems are not resampled as clusters): the intervals say
how sure the median of *these* problems is, not how it would move on other problems.
"""

from __future__ import annotations

import math

import numpy as np

#: Bootstrap resamples per interval.
RESAMPLES = 2000
#: Confidence level of the intervals.
LEVEL = 0.95


def _clean(x) -> np.ndarray:
    a = np.asarray(list(x), dtype=float)
    return a[np.isfinite(a)]


def median_ci(x, seed: int = 0) -> tuple[float, float, float]:
    """Median of ``x`` (non-finite values dropped) and its bootstrap 95 % interval: (median, low, high)."""
    a = _clean(x)
    if a.size == 0:
        return math.nan, math.nan, math.nan
    m = float(np.median(a))
    if a.size < 3 or np.all(a == a[0]):
        return m, m, m
    from scipy import stats  # late: sweep workers import this package and never need scipy.stats

    res = stats.bootstrap((a,), np.median, n_resamples=RESAMPLES, confidence_level=LEVEL,
                          method="percentile", random_state=np.random.default_rng(seed))  # fmt: skip
    return m, float(res.confidence_interval.low), float(res.confidence_interval.high)


def ratio_ci(x, y, seed: int = 0) -> tuple[float, float, float]:
    """median(x) / median(y) and its bootstrap 95 % interval, x and y resampled independently."""
    a, b = _clean(x), _clean(y)
    if a.size == 0 or b.size == 0 or np.median(b) == 0:
        return math.nan, math.nan, math.nan
    r = float(np.median(a) / np.median(b))
    if a.size < 3 or b.size < 3:
        return r, math.nan, math.nan

    def stat(u, v, axis=-1):
        return np.median(u, axis=axis) / np.median(v, axis=axis)

    from scipy import stats

    res = stats.bootstrap((a, b), stat, n_resamples=RESAMPLES, confidence_level=LEVEL, method="percentile",
                          vectorized=True, random_state=np.random.default_rng(seed))  # fmt: skip
    return r, float(res.confidence_interval.low), float(res.confidence_interval.high)


def fmt_ci(m: float, lo: float, hi: float, scale: float = 1.0, digits: int = 2) -> str:
    """``m [lo, hi]`` scaled, or ``-`` when undefined."""
    if not math.isfinite(m):
        return "-"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return f"{m * scale:.{digits}f}"
    return f"{m * scale:.{digits}f} [{lo * scale:.{digits}f}, {hi * scale:.{digits}f}]"
