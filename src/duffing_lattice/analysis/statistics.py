"""Statistics of the Monte Carlo study: RSD profiles and acceptance rates with exact intervals."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) binomial confidence interval for k successes in n trials.

    The interval of ``scipy.stats.binomtest(k, n).proportion_ci(method="exact")`` (to 5e-13: that
    one solves for the beta quantiles with brentq), from the beta quantiles directly
    (:func:`clopper_pearson_many`); (nan, nan) when n = 0.

    Examples
    --------
    >>> clopper_pearson(0, 10)[0], clopper_pearson(10, 10)[1]
    (0.0, 1.0)
    >>> [round(x, 6) for x in clopper_pearson(5, 10)]
    [0.187086, 0.812914]
    """
    lo, hi = clopper_pearson_many(np.array([k]), np.array([n]), level)
    return float(lo[0]), float(hi[0])


def clopper_pearson_many(k: npt.ArrayLike, n: npt.ArrayLike, level: float = 0.95
                         ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """:func:`clopper_pearson` of arrays of k and n at once (broadcast): lower = B(a/2; k, n-k+1),
    upper = B(1-a/2; k+1, n-k) with a = 1 - level, 0 and 1 at k = 0 and k = n; NaN where n <= 0.
    A Monte Carlo's table scores thousands of cells, one vectorised call instead of a root search
    each. The quantiles are ``scipy.special.betaincinv``, the function behind
    ``scipy.stats.beta.ppf`` (bitwise the same on 200 000 random (k, n), n < 5000): scipy.stats
    took 0.87 s to import in the Monte Carlo's finalize, at the end of the run."""
    from scipy.special import betaincinv

    kk, nn = np.broadcast_arrays(np.asarray(k, dtype=float), np.asarray(n, dtype=float))
    a = 1.0 - float(level)
    with np.errstate(invalid="ignore", divide="ignore"):
        lo = np.where(kk > 0, betaincinv(np.maximum(kk, 1.0), nn - kk + 1.0, a / 2.0), 0.0)
        hi = np.where(kk < nn, betaincinv(kk + 1.0, np.maximum(nn - kk, 1.0), 1.0 - a / 2.0), 1.0)
    bad = nn <= 0
    return np.where(bad, np.nan, lo), np.where(bad, np.nan, hi)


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
