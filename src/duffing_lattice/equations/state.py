"""State layouts shared by every model: real vectors, complex A split into real and imaginary parts."""

from __future__ import annotations

from typing import Any, Callable, Mapping

import numpy as np

from ..errors import ParameterError
from ..params import close_match


def explicit_state(value: Any, n: int, name: str) -> np.ndarray:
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


def harmonic_series(coeffs: Mapping[Any, np.ndarray], t: np.ndarray, scale: float = 1.0) -> np.ndarray:
    """u(t) = sum_w Re(c_w exp(i w scale t)) over the coefficients {w: c_w} (c_w of shape (N,)),
    in their order; shape (N, len(t)). ``scale`` turns harmonic numbers into frequencies (Theta)."""
    out: np.ndarray | None = None
    for w, c in coeffs.items():
        term = np.real(np.multiply.outer(c, np.exp(1j * w * scale * t)))
        out = term if out is None else out + term
    if out is None:
        raise ValueError("harmonic_series needs at least one coefficient")
    return out


def amplitude_state(kind: Any, N: int, rest: Callable[[], np.ndarray]) -> np.ndarray:
    """Initial state of an amplitude model: ``"rest"`` (``rest()``, complex (N,)), ``"zero"``, a
    complex A of length N, a real Re A of length N, or the real layout of length 2N."""
    if isinstance(kind, str):
        if kind == "rest":
            return split_complex(np.asarray(rest(), dtype=complex))
        if kind == "zero":
            return np.zeros(2 * N)
        raise ParameterError([("A0", f"unknown initial state {kind!r}; use 'rest', 'zero' or an array"
                               + close_match(kind, ("rest", "zero")))])
    arr = np.asarray(kind)
    if np.iscomplexobj(arr):
        flat = arr.reshape(-1)
        if flat.size != N:
            raise ParameterError([("A0", f"complex A0 must have length N = {N}, got {flat.size}")])
        if not np.all(np.isfinite(flat)):
            raise ParameterError([("A0", "must be finite (no NaN or inf)")])
        return split_complex(flat.astype(complex))
    if arr.size == N:
        return explicit_state(np.concatenate([np.ravel(arr), np.zeros(N)]), 2 * N, "A0")
    if arr.size != 2 * N:
        # the lengths it takes ("must have length 2N" alone hid that N is accepted)
        raise ParameterError([("A0", f"must have length N = {N} (A, complex, or Re A) or 2N = {2 * N} "
                                     f"([Re A; Im A]), got {arr.size}")])
    return explicit_state(arr, 2 * N, "A0")
