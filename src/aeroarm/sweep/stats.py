"""Interval estimates of a sweep's report: bootstrap intervals of a statistic, the Wilson interval of a
rate, the empirical CDF, Spearman's rank correlation. Confidence levels are two-sided."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

#: Bootstrap resamples of every interval of the report (the Monte Carlo error of a 95 % bound is then
#: well under its sampling error for the run counts of a sweep).
N_RESAMPLES = 2000


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (Wilson 1927; Brown, Cai and DasGupta 2001, (4)):
    ``(p + z^2/2n -+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n)``, z the normal quantile of
    ``1 - (1 - confidence)/2``. ``n = 0``: (NaN, NaN)."""
    from scipy.special import ndtri

    if n <= 0:
        return math.nan, math.nan
    if not 0 <= k <= n:
        raise ValueError(f"k = {k} successes of n = {n}: expected 0 <= k <= n")
    z = float(ndtri(1.0 - (1.0 - confidence) / 2.0))
    p = k / n
    den = 1.0 + z * z / n
    center = (p + z * z / (2 * n)) / den
    half = z / den * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    # k = 0 and k = n: the bounds 0 and 1 are exact (center -+ half rounds a few ulps off them)
    return (0.0 if k == 0 else max(0.0, center - half)), (1.0 if k == n else min(1.0, center + half))


def bootstrap_interval(x, statistic: Callable = np.mean, *, confidence: float = 0.95, n_resamples: int = N_RESAMPLES,
                       seed: int = 0) -> tuple[float, float, float]:
    """``(statistic(x), low, high)``: the BCa bootstrap interval (Efron 1987; ``scipy.stats.bootstrap``) of
    ``statistic`` (vectorised: it takes ``axis``), seeded. Fewer than 2 values: NaN bounds; all values
    equal: the value for both bounds (every resample gives it); a BCa bound that cannot be computed
    falls back to the percentile interval."""
    from scipy import stats

    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    est = float(statistic(x, axis=-1))
    if len(x) < 2:
        return est, math.nan, math.nan
    if np.all(x == x[0]):
        return est, est, est
    for method in ("BCa", "percentile"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # BCa's degenerate-distribution warning: the fallback handles it
            res = stats.bootstrap((x,), statistic, confidence_level=confidence, n_resamples=n_resamples,
                                  method=method, vectorized=True, rng=np.random.default_rng(seed)) \
                if _has_rng() else stats.bootstrap((x,), statistic, confidence_level=confidence,
                                                   n_resamples=n_resamples, method=method, vectorized=True,
                                                   random_state=np.random.default_rng(seed))
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            return est, lo, hi
    return est, math.nan, math.nan


def _has_rng() -> bool:
    import inspect

    from scipy import stats

    return "rng" in inspect.signature(stats.bootstrap).parameters


def percentile(q: float) -> Callable:
    """A vectorised statistic: the ``q``-th percentile (linear interpolation, NumPy's default)."""

    def stat(x, axis=-1):
        return np.percentile(x, q, axis=axis)

    stat.__name__ = f"p{q:g}"
    return stat


def ecdf(x) -> tuple[np.ndarray, np.ndarray]:
    """The empirical CDF of the finite values of ``x``: sorted values and ``i / n`` at each."""
    v = np.sort(np.asarray(x, float)[np.isfinite(np.asarray(x, float))])
    return v, np.arange(1, len(v) + 1) / max(1, len(v))


def spearman(x, y) -> tuple[float, float, int]:
    """Spearman's rank correlation of ``x`` and ``y`` over the pairs where both are finite:
    ``(rho, two-sided p-value, pairs)``; NaN when fewer than 3 pairs or one side is constant."""
    from scipy import stats

    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    n = int(ok.sum())
    if n < 3 or np.all(x[ok] == x[ok][0]) or np.all(y[ok] == y[ok][0]):
        return math.nan, math.nan, n
    res = stats.spearmanr(x[ok], y[ok])
    return float(res.statistic), float(res.pvalue), n
