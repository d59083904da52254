"""Localization and the soliton classification of the robustness study.

The paper (Section "On the robustness...", after [BARBOSA2025134612]) calls a sample a soliton when
(i) it met the steady-state criterion, (ii) its peak amplitude lies in [0.25 REF, 4 REF], REF the
maximum |A| without uncertainty, and (iii) after identifying the peaks of |A_n| (local maxima of
the profile) the second-highest peak is at most 0.5 of the highest. It leaves open whether the
chain ends count as peaks, whether the impurity-free "reference pattern" is subtracted first, and
any prominence threshold; those are the options of :class:`SolitonRule`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .readings import local_maxima


@dataclass(frozen=True)
class SolitonRule:
    """Classification options; the defaults are the literal reading of the paper.

    Parameters
    ----------
    band : (low, high)
        Peak amplitude band in units of REF: [0.25, 4].
    max_ratio : float
        Largest admissible second-peak / highest-peak ratio: 0.5.
    ends_are_peaks : bool
        Count a chain end higher than its neighbour as a peak (default no: interior local maxima,
        as ``scipy.signal.find_peaks`` does).
    subtract_reference : bool
        Detect peaks on |A| - |A_reference| (the impurity-free profile), default no.
    prominence : float
        Minimum peak prominence, in units of REF (default 0: every local maximum).
    """

    band: tuple[float, float] = (0.25, 4.0)
    max_ratio: float = 0.5
    ends_are_peaks: bool = False
    subtract_reference: bool = False
    prominence: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def profile_peaks(profile: np.ndarray, *, ends_are_peaks: bool = False, prominence: float = 0.0) -> np.ndarray:
    """Indices of the local maxima of a 1-D profile."""
    # imported here: scipy.signal takes ~0.35 s to import, a third of the package's import, and
    # only this per-profile reference needs it (the batched studies use readings.local_maxima)
    from scipy.signal import find_peaks

    x = np.asarray(profile, dtype=float)
    if x.size == 0 or not np.all(np.isfinite(x)):
        return np.empty(0, dtype=int)
    if ends_are_peaks:
        # A sentinel below every value on each side turns higher ends into ordinary peaks.
        pad = np.min(x) - 1.0 - abs(np.min(x))
        idx, _ = find_peaks(np.concatenate([[pad], x, [pad]]), prominence=prominence or None)
        return idx - 1
    idx, _ = find_peaks(x, prominence=prominence or None)
    return idx


@dataclass(frozen=True)
class Classification:
    soliton: bool
    peak: float          # max_n |A_n|
    ratio: float         # second-highest peak / highest peak (0 with one peak, NaN with none)
    n_peaks: int
    in_band: bool


def classify_soliton(A_abs: np.ndarray, converged: bool, REF: float, rule: SolitonRule = SolitonRule(),
                     reference: np.ndarray | None = None) -> Classification:
    """Apply the paper's three criteria to one steady profile |A_n|."""
    A_abs = np.asarray(A_abs, dtype=float)
    if not np.all(np.isfinite(A_abs)):
        return Classification(False, np.nan, np.nan, 0, False)
    peak = float(np.max(A_abs))
    lo, hi = rule.band
    in_band = bool(lo * REF <= peak <= hi * REF)
    prof = A_abs - reference if (rule.subtract_reference and reference is not None) else A_abs
    idx = profile_peaks(prof, ends_are_peaks=rule.ends_are_peaks, prominence=rule.prominence * REF)
    if idx.size == 0:
        ratio = np.nan
    elif idx.size == 1:
        ratio = 0.0
    else:
        v = np.sort(prof[idx])[::-1]
        ratio = float(v[1] / v[0]) if v[0] > 0 else np.nan
    ok = bool(converged and in_band and idx.size >= 1 and np.isfinite(ratio) and ratio <= rule.max_ratio)
    return Classification(ok, peak, ratio, int(idx.size), in_band)


def peak_ratios(A_abs: np.ndarray, REF: np.ndarray, rule: SolitonRule = SolitonRule(),
                reference: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`classify_soliton`'s ``peak`` and ``ratio`` for many profiles at once: A_abs (S, N)
    with REF (S,) (or one REF for all); both (S,), NaN for a profile that is not finite. The
    peaks come from :func:`analysis.readings.local_maxima`, equal to ``find_peaks`` row by row."""
    A = np.atleast_2d(np.asarray(A_abs, dtype=float))
    S, N = A.shape
    REF = np.broadcast_to(np.asarray(REF, dtype=float), (S,))
    finite = np.all(np.isfinite(A), axis=1)
    prof = A - reference if (rule.subtract_reference and reference is not None) else A
    prof = np.where(finite[:, None], prof, 0.0)
    need = rule.prominence > 0.0
    mask, prom = local_maxima(prof, rule.ends_are_peaks, prominences=need)
    if need:
        mask = mask & (np.nan_to_num(prom, nan=-np.inf) >= rule.prominence * REF[:, None])
    n_peaks = mask.sum(axis=1)
    vals = np.sort(np.where(mask, prof, -np.inf), axis=1)
    v1 = vals[:, -1]
    v2 = vals[:, -2] if N > 1 else np.full(S, -np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        two = np.where(v1 > 0, v2 / np.where(v1 > 0, v1, 1.0), np.nan)
    ratio = np.where(n_peaks == 0, np.nan, np.where(n_peaks == 1, 0.0, two))
    peak = np.where(finite, np.max(np.where(finite[:, None], A, 0.0), axis=1), np.nan)
    return peak, np.where(finite, ratio, np.nan)


def localization_ratio(profile: np.ndarray) -> float:
    """max / median of a profile: 1 for a flat chain, large for a localized state."""
    p = np.asarray(profile, dtype=float)
    m = float(np.median(p))
    return float(np.max(p) / m) if m > 0 else np.nan
