"""Statistics of the Monte Carlo study: RSD profiles and acceptance rates with exact intervals."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.stats import binomtest


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) binomial confidence interval for k successes in n trials.

    ``scipy.stats.binomtest(k, n).proportion_ci(method="exact")``; (nan, nan) when n = 0.

    Examples
    --------
    >>> clopper_pearson(0, 10)[0], clopper_pearson(10, 10)[1]
    (0.0, 1.0)
    >>> [round(x, 6) for x in clopper_pearson(5, 10)]
    [0.187086, 0.812914]
    """
    if n <= 0:
        return (np.nan, np.nan)
    ci = binomtest(k, n).proportion_ci(confidence_level=level, method="exact")
    return float(ci.low), float(ci.high)


def rsd(samples: npt.ArrayLike, axis: int = 0) -> npt.NDArray[np.float64]:
    """Relative standard deviation SD / mean along ``axis`` (sample SD, ddof = 1), NaN-aware."""
    x = np.asarray(samples, dtype=float)
    ok = np.isfinite(x)
    n = ok.sum(axis=axis)
    x0 = np.where(ok, x, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = x0.sum(axis=axis) / n
        dev = np.where(ok, x - np.expand_dims(mean, axis), 0.0)
        sd = np.sqrt((dev**2).sum(axis=axis) / (n - 1))
        out = sd / mean
    res: npt.NDArray[np.float64] = np.where(n >= 2, out, np.nan)
    return res
