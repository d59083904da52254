"""Statistics of the Monte Carlo study: RSD profiles and acceptance rates with exact intervals."""

from __future__ import annotations

import numpy as np
from scipy.stats import beta


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) binomial confidence interval for k successes in n trials."""
    if n <= 0:
        return (np.nan, np.nan)
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


def rsd(samples: np.ndarray, axis: int = 0) -> np.ndarray:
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
    return np.where(n >= 2, out, np.nan)


def rsd_summary(samples: np.ndarray) -> dict[str, float]:
    """min, max and mean over sites of the per-site RSD of (sample, site) data."""
    r = rsd(samples, axis=0)
    if not np.any(np.isfinite(r)):
        return {"min": np.nan, "max": np.nan, "mean": np.nan}
    return {"min": float(np.nanmin(r)), "max": float(np.nanmax(r)), "mean": float(np.nanmean(r))}
