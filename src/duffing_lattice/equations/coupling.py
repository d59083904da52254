"""The coupling operator Delta_k{X} = 2 X_n - X_{n+k} - X_{n-k} under each boundary condition.

Appendix table "auxiliares_sec_2", last row. Sites are axis 0 of ``X``; any trailing axes
(a batch) are carried along. Cost O(N) per order k, no N x N matrix.

Boundaries
----------
fixed
    X = 0 outside the chain: a site within k of an end is tied to the wall by the k-th spring.
free
    no spring past the end: the missing neighbour contributes nothing.
periodic
    X_{n+N} = X_n.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np


def neighbour_difference(X: np.ndarray, k: int, boundary: str, side: int) -> np.ndarray:
    """``X_n - X_{n + side*k}`` for every site n, with the chain's boundary (side = +1 or -1).

    Parameters
    ----------
    X : ndarray, shape (N, ...)
    k : int, 1 <= k < N
    boundary : {"fixed", "free", "periodic"}
    side : {+1, -1}
    """
    if boundary == "periodic":
        return X - np.roll(X, -side * k, axis=0)
    out = X.copy()
    if side > 0:
        out[:-k] -= X[k:]
        if boundary == "free":
            out[-k:] = 0.0
    else:
        out[k:] -= X[:-k]
        if boundary == "free":
            out[:k] = 0.0
    return out


def delta(X: np.ndarray, k: int, boundary: str) -> np.ndarray:
    """Delta_k{X}_n = 2 X_n - X_{n+k} - X_{n-k}, shape of ``X``; Delta_0 = 0."""
    if k == 0:
        return np.zeros_like(X)
    return neighbour_difference(X, k, boundary, +1) + neighbour_difference(X, k, boundary, -1)


def bond_sum(X: np.ndarray, chi_l: Sequence[float], boundary: str) -> np.ndarray:
    """sum_k chi_l^(k) (D^-_k{X} + D^+_k{X}) = sum_k chi_l^(k) Delta_k{X}, sites on axis 0, with
    the arithmetic of the compiled kernels' bond sums (k by k from zero, the k = 0 terms skipped)."""
    out = np.zeros(np.shape(X))
    for k, cl in enumerate(chi_l, start=1):
        if cl == 0.0:
            continue
        out += cl * (neighbour_difference(X, k, boundary, -1) + neighbour_difference(X, k, boundary, 1))
    return out


def bond_differences(X: np.ndarray, k: int, boundary: str) -> np.ndarray:
    """Elongation of every k-th-neighbour spring once (walls included for fixed ends).

    Used for the potential energy: sum over bonds of b^2/2 has gradient Delta_k{X}.
    """
    if boundary == "periodic":
        return X - np.roll(X, -k, axis=0)
    if boundary == "free":
        return X[:-k] - X[k:]
    pad = np.zeros((k,) + X.shape[1:], dtype=X.dtype)
    Xp = np.concatenate([pad, X, pad], axis=0)
    return Xp[:-k] - Xp[k:]


def mix_weight_terms(chi_l: Sequence[Any]) -> list[Any]:
    """Weights w_m, m = 0..2 alpha, with F_chi_l_chi_l = sum_m w_m Delta_m{A}, for any number type
    (floats here, SymPy symbols in ``derive/check.py``).

    From F = sum_k sum_j chi_l^(k) chi_l^(j) [Delta_{|k-j|}/4 + Delta_{k+j}/4 - Delta_j/2 - Delta_k/2]
    (Appendix table "auxiliares_sec_2"; Delta_0 = 0).
    """
    alpha = len(chi_l)
    w: list[Any] = [0 * 1.0 for _ in range(2 * alpha + 1)]
    for k in range(1, alpha + 1):
        for j in range(1, alpha + 1):
            c = chi_l[k - 1] * chi_l[j - 1]
            if c == 0:
                continue
            if k != j:
                w[abs(k - j)] += c / 4
            w[k + j] += c / 4
            w[j] -= c / 2
            w[k] -= c / 2
    w[0] = 0 * 1.0
    return w


def mix_weights(chi_l: Sequence[float]) -> np.ndarray:
    """:func:`mix_weight_terms` as a float array (the compiled kernels' ``wmix``)."""
    return np.array(mix_weight_terms([float(c) for c in chi_l]), dtype=float)
