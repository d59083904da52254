"""State layouts shared by every model: real vectors, complex A split into real and imaginary parts."""

from __future__ import annotations

import numpy as np

from ..params import ParameterError


def explicit_state(value, n: int, name: str) -> np.ndarray:
    """A user-given state as a finite float vector of length n (clear error otherwise)."""
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError([(name, f"must be a list of {n} numbers")]) from None
    if arr.size != n:
        raise ParameterError([(name, f"must have length {n}, got {arr.size}")])
    if not np.all(np.isfinite(arr)):
        raise ParameterError([(name, "must be finite (no NaN or inf)")])
    return arr.copy()


def split_complex(A: np.ndarray) -> np.ndarray:
    """Complex A, shape (N, ...) -> real state [Re A; Im A], shape (2N, ...)."""
    return np.concatenate([A.real, A.imag], axis=0)


def join_complex(y: np.ndarray) -> np.ndarray:
    """Real state [Re A; Im A], shape (2N, ...) -> complex A, shape (N, ...)."""
    N = y.shape[0] // 2
    return y[:N] + 1j * y[N:]
