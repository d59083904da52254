"""The displacement u_n(t) rebuilt from A_n, and the kinetic energy E_c.

Eq. "solu_1DOF" (valid for the chain with mu(n), per site):

    u_n(t) = a_n cos(3 Theta t - gamma_n) + (2 Lambda_n + eps Pi_2) cos(Theta t)
             + eps Pi_1 sin(Theta t) + NRT,

with A_n = a_n e^{-i gamma_n} / 2 (Eq. "polar") and Pi_1, Pi_2 of Appendix table "tabela Ec".
The non-resonant terms (NRT, harmonics 5, 7 and 9 Theta of u1 in Eq. "solu_u01") are dropped as
in the paper unless ``nrt=True``.

A reconstruction is returned as harmonic coefficients ``c_h`` (complex, per site) such that
``u_n(t) = sum_h Re(c_h[n] exp(i h Theta t))``.
"""

from __future__ import annotations

from typing import Any, Mapping, TypeAlias

import numpy as np
import numpy.typing as npt

from ..params import Chain, site_rows
from .coupling import delta
from .state import harmonic_series


#: A number or an array of them (per site, per root): the Pi's broadcast like numpy.
Real: TypeAlias = "float | npt.NDArray[np.float64]"


def Pi_1(a: Real, gamma: Real, Lam: Real, zeta: Real, Theta: float, sign: int) -> Real:
    """Pi_1 = +-3 a Lambda^2 sin(gamma) / (4 Theta (Theta - 1)) - 4 Theta Lambda zeta / (Theta^2 - 1)
    (Appendix table "tabela Ec"; ``zeta`` is zeta_eps).

    Examples
    --------
    >>> round(float(Pi_1(1.0, 0.0, 1.0, 0.5, 0.5, 1)), 12)   # -4 (0.5)(0.5) / (0.25 - 1)
    1.333333333333
    """
    return (sign * 3.0 * a * Lam**2 * np.sin(gamma) / (4.0 * Theta * (Theta - 1.0))
            - 4.0 * Theta * Lam * zeta / (Theta**2 - 1.0))


def Pi_2(a: Real, gamma: Real, Lam: Real, mu: Real, Theta: float, sign: int) -> Real:
    """Pi_2 = +-3 a Lambda^2 cos(gamma) / (4 Theta (Theta - 1))
    + (+-3 Lambda (a^2 + 2 Lambda^2) + 2 Lambda mu) / (Theta^2 - 1)   (Appendix table "tabela Ec").

    The isolated oscillator (Section 3) is ``mu = 0``.
    """
    return (sign * 3.0 * a * Lam**2 * np.cos(gamma) / (4.0 * Theta * (Theta - 1.0))
            + (sign * 3.0 * Lam * (a**2 + 2.0 * Lam**2) + 2.0 * Lam * mu) / (Theta**2 - 1.0))


def polar(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a_n, gamma_n) with A_n = a_n e^{-i gamma_n} / 2 (Eq. "polar")."""
    return 2.0 * np.abs(A), -np.angle(A)


def lambda_coupling(chain: Chain) -> np.ndarray:
    """sum_k chi_l^(k) Delta_k{Lambda} / (Theta^2 - 1), shape (N,).

    The term of u1 at Theta that the printed Eq. "solu_u01" lacks (``terms="derived"``): the
    coupling acting on the forced part Lambda_n e^{i Theta T0}. It vanishes for uniform K_n on a
    periodic chain, not at fixed ends (Lambda = 0 beyond the wall) or with site-dependent K_n.
    """
    out: np.ndarray = lambda_coupling_many([chain])[0]
    return out


def lambda_coupling_many(chains: list[Chain], Lambda: np.ndarray | None = None) -> np.ndarray:
    """:func:`lambda_coupling` of many chains of one N, shape (B, N): chains that share the
    couplings and the boundary in one array operation (sites first, as ``delta`` takes them).
    ``Lambda`` (B, N): the chains' Lambda rows where the caller has them already."""
    out = np.empty((len(chains), chains[0].N if chains else 0))
    Lam_all = site_rows(chains, "Lambda") if Lambda is None else np.asarray(Lambda)
    Theta = np.array([c.Theta for c in chains])
    groups: dict[tuple[Any, ...], Any] = {}
    for b, c in enumerate(chains):
        groups.setdefault((c.chi_l, c.boundary), []).append(b)          # Chain keeps chi_l a tuple of float
    if len(groups) == 1:
        groups = dict.fromkeys(groups, slice(None))                     # the usual batch: no fancy-index copy
    for (chi_l, boundary), idx in groups.items():
        Lam = np.ascontiguousarray(Lam_all[idx].T)                       # (N, B)
        acc = np.zeros_like(Lam)
        for k, chi in enumerate(chi_l, start=1):
            if chi != 0.0:
                acc += chi * delta(Lam, k, boundary)
        out[idx] = (acc / (Theta[idx] ** 2 - 1.0)).T
    return out


def harmonics(A: np.ndarray, chain: Chain, *, order: int = 1, nrt: bool = False,
              terms: str = "derived") -> dict[int, np.ndarray]:
    """Harmonic coefficients of the reconstructed u_n(t).

    Parameters
    ----------
    A : complex ndarray, shape (N,)
        Steady amplitude (rotating frame).
    order : {0, 1}
        0: leading order u0 = 2 Lambda cos(Theta t) + a cos(3 Theta t - gamma);
        1: plus the eps u1 corrections at Theta (Eq. "solu_1DOF").
    nrt : bool
        Also keep the non-resonant harmonics 5, 7, 9 Theta of eps u1 (Eq. "solu_u01").
    terms : {"derived", "paper"}
        ``"derived"`` adds :func:`lambda_coupling` to u1 at Theta.

    Returns
    -------
    dict h -> complex ndarray (N,), with u_n(t) = sum_h Re(c_h e^{i h Theta t}).
    """
    c = chain
    Lam, mu, zeta, Th, s, eps = c.Lambda, c.mu, c.zeta_eps, c.Theta, c.sign, c.eps
    A = np.asarray(A, dtype=complex)
    out = {1: 2.0 * Lam + 0j, 3: 2.0 * A}
    if order >= 1:
        a, g = polar(A)
        # Re(c e^{i Theta t}) = Re(c) cos - Im(c) sin, so c_1 gains eps (Pi_2 - i Pi_1).
        out[1] = out[1] + eps * (Pi_2(a, g, Lam, mu, Th, s) - 1j * Pi_1(a, g, Lam, zeta, Th, s))
        if terms == "derived":
            out[1] = out[1] + 2.0 * eps * lambda_coupling(c)
        if nrt:
            out[5] = 2.0 * eps * s * (3.0 * Lam * A**2 / ((Th - 1.0) * (Th - 3.0))
                                      + 3.0 * Lam**2 * A / (4.0 * Th * (Th + 1.0)))
            out[7] = 2.0 * eps * s * 3.0 * Lam * A**2 / ((Th + 1.0) * (Th + 3.0))
            out[9] = 2.0 * eps * s * A**3 / 8.0
    return out


def evaluate(coeffs: dict[int, np.ndarray], Theta: float, t: np.ndarray) -> np.ndarray:
    """u_n(t) from harmonic coefficients; t shape (M,) -> shape (N, M)."""
    return harmonic_series(coeffs, np.asarray(t, dtype=float), Theta)


#: Newton steps that refine the best grid sample of max_t |u(t)|; quadratic convergence from
#: within one grid spacing reaches rounding in 3-4 steps, the rest are a margin.
NEWTON_STEPS = 8


def amplitude(coeffs: Mapping[Any, npt.ArrayLike], Theta: float, samples: int = 2048) -> npt.NDArray[np.float64]:
    """max_t |u_n(t)| over one period 2 pi / Theta of u_n(t) = sum_h Re(c_h[n] e^{i h Theta t}), shape (N,).

    This is THE max|u| of the package (Eq. "solu_1DOF" reconstructions of the chain, the 1-DOF
    analysis, a simulation's observables); its compiled form ``solvers.time_results._max_abs_u``
    (the same method on a coarser grid refined from several candidates, equal to this to 1e-13 in
    the tests) serves the steady states and the continuation's points. Method: ``samples``
    uniform samples bracket the global maximum,
    then Newton steps on u'(t) = 0 from the best sample, each kept within one grid spacing of
    it, refine it; the result is the larger of the best sample and the refined value.

    Why: u is a trigonometric polynomial whose derivatives are exact and cheap, so Newton
    converges quadratically and the result is accurate to rounding for any grid that resolves
    the highest harmonic (so that the best sample lies beside the global maximum). A parabola
    through three samples is only accurate to O((h_max Theta dt)^4) and a plain grid maximum to
    O((h_max Theta dt)^2). The keys ``h`` need not be integers (the frequency-response models
    give ``c`` per angular frequency w: pass h = w / w_min and Theta = w_min). NaN coefficients
    give NaN for that site.

    Examples
    --------
    >>> import numpy as np
    >>> float(amplitude({1: np.array([1.0]), 3: np.array([1.0])}, 0.3)[0])   # cos x + cos 3x
    2.0
    """
    hs = np.array([float(h) for h in coeffs], dtype=float)
    C = np.array(np.broadcast_arrays(*[np.asarray(c, dtype=complex) for c in coeffs.values()]))
    C = C.reshape(len(hs), -1)                                      # (H, N)
    w = (hs * Theta)[:, None]                                       # (H, 1)
    dt = 2.0 * np.pi / Theta / samples
    t = np.arange(samples) * dt
    u = np.abs(np.real(C.T @ np.exp(1j * w * t[None, :])))         # (N, M)
    j = np.argmax(u, axis=1)
    best = u[np.arange(u.shape[0]), j]
    t0 = t[j]
    tn = t0.copy()
    for _ in range(NEWTON_STEPS):
        ph = C * np.exp(1j * w * tn[None, :])
        d1 = np.sum(np.real(1j * w * ph), axis=0)
        d2 = np.sum(np.real(-(w**2) * ph), axis=0)
        step = np.where(d2 != 0.0, -d1 / np.where(d2 != 0.0, d2, 1.0), 0.0)
        tn = np.clip(tn + step, t0 - dt, t0 + dt)
    refined = np.abs(np.sum(np.real(C * np.exp(1j * w * tn[None, :])), axis=0))
    out: npt.NDArray[np.float64] = np.maximum(best, refined)
    return out


def kinetic_energy(A: np.ndarray, chain: Chain, terms: str = "derived") -> np.ndarray:
    """E_c = int_0^{2 pi/Theta} (du_n/dt)^2 dt of Eq. "E_c", per site.

    E_c = pi Theta (Pi_1^2 eps^2 + Pi_2^2 eps^2 + 4 Pi_2 Lambda_n eps + 9 a_n^2 + 4 Lambda_n^2),
    with Pi_2 gaining 2 :func:`lambda_coupling` for ``terms="derived"``.
    """
    c = chain
    a, g = polar(np.asarray(A, dtype=complex))
    Lam, eps, Th, s = c.Lambda, c.eps, c.Theta, c.sign
    p1 = Pi_1(a, g, Lam, c.zeta_eps, Th, s)
    p2 = Pi_2(a, g, Lam, c.mu, Th, s)
    if terms == "derived":
        p2 = p2 + 2.0 * lambda_coupling(c)
    return np.pi * Th * (p1**2 * eps**2 + p2**2 * eps**2 + 4.0 * p2 * Lam * eps + 9.0 * a**2 + 4.0 * Lam**2)
