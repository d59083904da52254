"""Results of the time integrations: :class:`SimulationResult` and :class:`SteadyState`.

Both are frozen :class:`~duffing_lattice.solvers.results.Result` objects (status, message, nfev,
t_end, read-only settings, provenance) whose arrays are read-only, so a result handed to a store
or a plot cannot change under it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
from ..jit import njit

from ..defaults import DEFAULT_TERMS
from ..equations import reconstruct
from ..equations.amplitude import RESONANCE_MODELS, make_equation
from ..params import Chain, site_rows
from .results import Result, read_only
from .stepper import running_max

__all__ = ["SimulationResult", "SteadyState", "amplitude_observables", "amplitude_observables_batch"]

#: Samples per period of the batched max|u| and the local maxima refined from (see :func:`_max_abs_u`).
COARSE_SAMPLES = 128
COARSE_CANDIDATES = 3
#: The fewest samples :func:`_max_abs_u` takes: a Newton iterate stays within ds = 2 pi / samples of
#: its sample, where a short Taylor series gives cos / sin of the offset to rounding.
MIN_SAMPLES = 64
#: A Newton step of :func:`_max_abs_u_sites` with h_max |step| below this (step in the phase s)
#: ends the iteration (the neglected term is below the rounding of max|u|; see there).
TAYLOR_PHASE = 5e-6


@dataclass(frozen=True, eq=False)
class SimulationResult(Result):
    """A time integration of one model over a fixed time (``simulate``).

    Attributes
    ----------
    model : str
    chain : Chain
    n_steps : int
        Accepted steps.
    wall_s : float
        Wall-clock seconds of the integration.
    y_end : ndarray, shape (2N,)
        The state at ``t_end`` (lattice [u; u'], amplitude models [Re A; Im A]).
    max_abs_u : ndarray (N,) or None
        Lattice: max_t |u_n| over the retained window.
    harmonics : mapping h -> complex ndarray (N,)
        Lattice: u_n ~ Re(c_h e^{i h Theta t}) over the retained window (read-only mapping).
    periodicity_residual : float
        Lattice: max|y(t_end) - y(t_end - T)| / max|y(t_end)|.
    t, y : ndarray (M,), (M, 2N) or None
        The stored samples (``store=True``): the retained window of the lattice, the whole run of
        an amplitude model, on a uniform grid.
    """

    model: str
    chain: Chain
    n_steps: int
    wall_s: float
    y_end: np.ndarray
    max_abs_u: np.ndarray | None = None
    harmonics: Mapping[int, np.ndarray] = field(default_factory=dict)
    periodicity_residual: float = float("nan")
    t: np.ndarray | None = None
    y: np.ndarray | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("y_end", "max_abs_u", "t", "y"):
            object.__setattr__(self, name, read_only(getattr(self, name)))
        object.__setattr__(self, "harmonics",
                           MappingProxyType({int(h): read_only(np.asarray(c)) for h, c in self.harmonics.items()}))

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state["harmonics"] = dict(self.harmonics)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        object.__setattr__(self, "harmonics", MappingProxyType(dict(self.harmonics)))

    @property
    def A(self) -> np.ndarray | None:
        """Complex amplitude history (M, N) for the amplitude models (stored samples)."""
        if self.model == "lattice" or self.y is None:
            return None
        N = self.chain.N
        return self.y[:, :N] + 1j * self.y[:, N:]

    @property
    def A_end(self) -> np.ndarray | None:
        """Complex amplitude (N,) at ``t_end`` for the amplitude models."""
        if self.model == "lattice":
            return None
        N = self.chain.N
        return self.y_end[:N] + 1j * self.y_end[N:]

    @property
    def u(self) -> np.ndarray | None:
        """Displacement history (M, N) when samples were stored for the lattice."""
        if self.model != "lattice" or self.y is None:
            return None
        return self.y[:, : self.chain.N]


def amplitude_observables(A: np.ndarray, chain: Chain, model: str, terms: str) -> tuple[np.ndarray, np.ndarray]:
    """``(u_amplitude, E_c)`` of a steady amplitude A (N,): max_t |u_n(t)| of the reconstruction
    (Eq. "solu_1DOF") and the kinetic energy of Eq. "E_c" per site (NaN where A is not finite)."""
    N = chain.N
    if not np.all(np.isfinite(A)):
        return np.full(N, np.nan), np.full(N, np.nan)
    if model in RESONANCE_MODELS:
        return _frequency_dict_amplitude(make_equation(chain, model, terms).harmonics(A), N)
    with np.errstate(over="ignore", invalid="ignore"):      # a diverged A (e.g. 1e100) gives inf / NaN, not a warning
        coeffs = reconstruct.harmonics(A, chain, order=1, terms=terms)
        return (np.asarray(reconstruct.amplitude(coeffs, chain.Theta), dtype=float),
                np.asarray(reconstruct.kinetic_energy(A, chain, terms), dtype=float))


def _max_abs_u(C: np.ndarray, hs: np.ndarray, samples: int = COARSE_SAMPLES, top: int = COARSE_CANDIDATES) -> np.ndarray:
    """max over one period of |u(s)|, u(s) = sum_h Re(C[h] e^{i h s}) (s = Theta t), for C (H, S).

    The method of :func:`reconstruct.amplitude` (the one max|u|: uniform samples, then
    ``reconstruct.NEWTON_STEPS`` Newton steps on u' = 0 kept within one spacing of the start, the
    larger of the sample and the refined value), in the phase s = Theta t so that sites of chains
    with different Theta share one table of cos / sin, on a coarser grid (``samples``) but refined
    from the ``top`` largest local maxima of the samples rather than from the best one only; one
    compiled loop over the sites (:func:`_max_abs_u_sites`). On 60 000 random sites with harmonics
    1 and 3 it equals ``reconstruct.amplitude`` (2048 samples) to 1e-13
    (tests/test_per_trajectory.py; 64 samples with 3 candidates missed 1, the best of 256 samples
    alone missed 6), at a fraction of the cost, and within a few units of rounding of 40-digit
    maxima (the same tests). The harmonics are whole numbers, so the Newton steps take cos / sin of
    h s as powers of exp(i s), and cos / sin of s from the samples' table and a Taylor series of
    the offset: no trig call in the iteration.
    """
    hs = np.ascontiguousarray(hs, dtype=np.float64)
    if hs.size == 0 or np.any(hs < 1) or np.any(hs != np.round(hs)):
        raise ValueError(f"harmonics must be whole numbers >= 1, got {hs}")
    if samples < MIN_SAMPLES:
        raise ValueError(f"samples must be >= {MIN_SAMPLES}, got {samples}")
    ds = 2.0 * np.pi / samples
    # odd harmonics only (1, 3): u(s + pi) = -u(s), so |u| repeats after half a period
    span = samples // 2 if np.all(np.mod(hs, 2) == 1) and samples % 2 == 0 else samples
    s = np.arange(span) * ds
    cos, sin = np.cos(hs[:, None] * s[None, :]), np.sin(hs[:, None] * s[None, :])    # (H, M)
    C = np.asarray(C, dtype=np.complex128)
    out = np.empty(C.shape[1])
    _max_abs_u_sites(np.ascontiguousarray(C.real), np.ascontiguousarray(C.imag), hs, cos, sin, ds,
                     min(int(top), span), reconstruct.NEWTON_STEPS, out)
    return out


@njit
def _max_abs_u_sites(Cr: np.ndarray, Ci: np.ndarray, hs: np.ndarray, cos: np.ndarray, sin: np.ndarray, ds: float,
                     top: int, steps: int, out: np.ndarray) -> None:  # pragma: no cover - runs compiled
    """:func:`_max_abs_u` for every site k: ``out[k]`` from the coefficients Cr[:, k] + i Ci[:, k]
    (``cos``, ``sin``: (H, M) the harmonics' tables at the samples s_m = m ds)."""
    H, M = cos.shape
    u = np.empty(M)
    h_max = 0
    for h in range(H):
        h_max = max(h_max, int(hs[h]))
    ch = np.empty(h_max + 1)          # cos(j s), sin(j s), j <= h_max, at the Newton iterate
    sh = np.empty(h_max + 1)
    taylor_step = TAYLOR_PHASE / h_max
    cand = np.empty(top, dtype=np.int64)
    # cos / sin of the samples s_m (libm, once a call): where each Newton iteration starts from
    cos_1 = np.empty(M)
    sin_1 = np.empty(M)
    for m in range(M):
        cos_1[m] = math.cos(m * ds)
        sin_1[m] = math.sin(m * ds)
    for k in range(Cr.shape[1]):
        bad = False
        for h in range(H):
            if not (np.isfinite(Cr[h, k]) and np.isfinite(Ci[h, k])):
                bad = True
        if bad:
            out[k] = np.nan
            continue
        # samples, harmonic by harmonic (unit stride: SIMD), then |u|; the usual two harmonics in
        # one pass (the same operations in the same order)
        a, c = Cr[0, k], Ci[0, k]
        if H == 2:
            a1, c1_ = Cr[1, k], Ci[1, k]
            for m in range(M):
                u[m] = abs((a * cos[0, m] - c * sin[0, m]) + (a1 * cos[1, m] - c1_ * sin[1, m]))
        else:
            for m in range(M):
                u[m] = a * cos[0, m] - c * sin[0, m]
            for h in range(1, H):
                a, c = Cr[h, k], Ci[h, k]
                for m in range(M):
                    u[m] += a * cos[h, m] - c * sin[h, m]
            for m in range(M):
                u[m] = abs(u[m])
        best = running_max(u, M, 0.0)
        # A candidate's refined value cannot exceed its sample by more than 0.5 max|u''| ds^2 (the
        # max within one spacing is a critical point or a neighbouring sample, which is lower):
        # samples below the best by more than that are never refined, the result unchanged.
        # (|C_h| by a root of the squares, rounded up by 1e-15: a bound, not a value, where
        # math.hypot cost as much as the samples' pass)
        curv = 0.0
        for h in range(H):
            curv += hs[h] * hs[h] * math.sqrt(Cr[h, k] * Cr[h, k] + Ci[h, k] * Ci[h, k])
        margin = 0.5 * curv * ds * ds * (1.0 + 1e-15)
        floor = best - margin
        # the `top` largest local maxima (periodic neighbours) above the floor, largest first
        n_c = 0
        for m in range(M):
            if u[m] < floor:
                continue
            after = u[m + 1] if m + 1 < M else u[0]
            before = u[m - 1] if m > 0 else u[M - 1]
            if u[m] >= before and u[m] >= after:
                if n_c < top:
                    cand[n_c] = m
                    n_c += 1
                elif u[m] > u[cand[n_c - 1]]:
                    cand[n_c - 1] = m
                else:
                    continue
                j = n_c - 1
                while j > 0 and u[cand[j]] > u[cand[j - 1]]:
                    cand[j], cand[j - 1] = cand[j - 1], cand[j]
                    j -= 1
        result = best
        for c in range(n_c):
            if u[cand[c]] + margin < result:
                break                   # sorted: the rest are lower still
            s0 = cand[c] * ds
            cos_s0 = cos_1[cand[c]]
            sin_s0 = sin_1[cand[c]]
            # start at the vertex of the parabola through the candidate and its two neighbours
            # (within half a spacing of it; Newton then needs two evaluations, not four)
            m0 = cand[c]
            u_l = u[m0 - 1] if m0 > 0 else u[M - 1]
            u_r = u[m0 + 1] if m0 + 1 < M else u[0]
            den = u_l - 2.0 * u[m0] + u_r
            sn = s0 + (0.5 * ds * (u_l - u_r) / den if den < 0.0 else 0.0)
            v = 0.0
            for it in range(steps + 1):
                # cos / sin of sn = s0 + d without a libm call: from the table's cos / sin of s0 and
                # the Taylor series of sin d and 1 - cos d (|d| <= ds <= 2 pi / MIN_SAMPLES: the
                # first terms left out are below 1e-18), added as small corrections so that the
                # result keeps the table's accuracy; then cos / sin of j sn as the powers of
                # exp(i sn), whose rounding grows like j (the Chebyshev recurrence
                # cos((j+1)s) = 2 cos(s) cos(js) - cos((j-1)s) multiplies an error of cos(sn) by up
                # to j^2 where cos(sn) is near +-1: 1e-15 of max|u| with the harmonic 5)
                d = sn - s0
                dd = d * d
                sin_d = d * (1.0 + dd * (-1.0 / 6.0 + dd * (1.0 / 120.0 + dd * (-1.0 / 5040.0
                                                                                 + dd * (1.0 / 362880.0)))))
                vers_d = dd * (0.5 + dd * (-1.0 / 24.0 + dd * (1.0 / 720.0 + dd * (-1.0 / 40320.0
                                                                                  + dd * (1.0 / 3628800.0)))))
                c1 = cos_s0 - (cos_s0 * vers_d + sin_s0 * sin_d)
                ch[0], sh[0] = 1.0, 0.0
                s1 = sin_s0 + (cos_s0 * sin_d - sin_s0 * vers_d)
                ch[1], sh[1] = c1, s1           # h_max >= 1 (_max_abs_u checks)
                for j in range(2, h_max + 1):
                    ch[j] = ch[j - 1] * c1 - sh[j - 1] * s1
                    sh[j] = sh[j - 1] * c1 + ch[j - 1] * s1
                v = 0.0
                d1 = 0.0
                d2 = 0.0
                for h in range(H):
                    w = hs[h]
                    j = int(w)
                    cs, sn_ = ch[j], sh[j]
                    v += Cr[h, k] * cs - Ci[h, k] * sn_
                    d1 += -w * (Cr[h, k] * sn_ + Ci[h, k] * cs)
                    d2 += -w * w * (Cr[h, k] * cs - Ci[h, k] * sn_)
                if it == steps:
                    break                       # v is u at the last iterate
                step = -d1 / d2 if d2 != 0.0 else 0.0
                moved = min(max(sn + step, s0 - ds), s0 + ds)
                if abs(moved - sn) < taylor_step:
                    # u at the Newton point from its Taylor series at sn: the neglected term,
                    # |u'''| |step|^3 / 6 <= (h_max |step|)^3 sum_h |C_h| / 6 < 2.1e-17 sum_h |C_h|,
                    # with sum_h |C_h| <= sqrt(2 H) max|u| (Parseval): 4.2e-17 max|u| for the two
                    # harmonics 1, 3, below its rounding (it ends most iterations a step earlier
                    # than a bound of 1e-7 on the step did)
                    step = moved - sn
                    v += d1 * step + 0.5 * d2 * step * step
                    break
                sn = moved
            if abs(v) > result:
                result = abs(v)
        out[k] = result


def amplitude_observables_batch(A: np.ndarray, chains: list[Chain], model: str, terms: str,
                                polar: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`amplitude_observables` of B steady amplitudes A (B, N) at once: ``(u_amplitude, E_c)``,
    each (B, N). The reconstruction of Eq. "solu_1DOF" at order 1 (``reconstruct.harmonics``) and
    Eq. "E_c" (``reconstruct.kinetic_energy``) from ``reconstruct``'s pieces (``polar``, ``Pi_1``,
    ``Pi_2``, ``lambda_coupling``) on (B, N) arrays, and one batched max|u| for every site of the
    batch; rows with a non-finite A are NaN. Resonance models go chain by chain. ``polar``:
    ``reconstruct.polar(A)`` where the caller has it already (the ensemble stores |A| and arg A)."""
    A = np.asarray(A, dtype=complex)
    B, N = A.shape
    if model in RESONANCE_MODELS:
        pairs = [amplitude_observables(A[b], chains[b], model, terms) for b in range(B)]
        return np.array([p[0] for p in pairs]).reshape(B, N), np.array([p[1] for p in pairs]).reshape(B, N)
    u_amp = np.full((B, N), np.nan)
    E_c = np.full((B, N), np.nan)
    ok = np.flatnonzero(np.all(np.isfinite(A), axis=1))
    if ok.size == 0:
        return u_amp, E_c
    cs = [chains[b] for b in ok]
    Lam, mu, zeta = site_rows(cs, "Lambda"), site_rows(cs, "mu"), site_rows(cs, "zeta_eps")
    Th: Any = np.array([c.Theta for c in cs])[:, None]      # reconstruct's formulas are elementwise
    eps = np.array([c.eps for c in cs])[:, None]
    sgn: Any = np.array([c.sign for c in cs], dtype=float)[:, None]
    with np.errstate(over="ignore", invalid="ignore"):      # a diverged A gives inf / NaN, not a warning
        a, g = reconstruct.polar(A[ok]) if polar is None else (polar[0][ok], polar[1][ok])
        p1 = reconstruct.Pi_1(a, g, Lam, zeta, Th, sgn)
        p2 = reconstruct.Pi_2(a, g, Lam, mu, Th, sgn)
        if terms == "derived":
            p2 = p2 + 2.0 * reconstruct.lambda_coupling_many(cs, Lam)
        c1 = 2.0 * Lam + eps * (p2 - 1j * p1)                 # reconstruct.harmonics(order=1)
        c3 = 2.0 * A[ok]
        u_amp[ok] = _max_abs_u(np.stack([c1.reshape(-1), c3.reshape(-1)]), np.array([1.0, 3.0])).reshape(-1, N)
        E_c[ok] = np.pi * Th * (p1**2 * eps**2 + p2**2 * eps**2 + 4.0 * p2 * Lam * eps + 9.0 * a**2 + 4.0 * Lam**2)
    return u_amp, E_c


def _frequency_dict_amplitude(coeffs: Mapping[float, Any], N: int) -> tuple[np.ndarray, np.ndarray]:
    """max_t |u_n| (:func:`reconstruct.amplitude`, the one max|u|) and int (du/dt)^2 over the
    common period of u ~ sum_w Re(c_w e^{i w t})."""
    w_min = min(coeffs)
    T = 2.0 * np.pi / w_min
    u_amp = reconstruct.amplitude({w / w_min: c for w, c in coeffs.items()}, w_min)
    E = sum(0.5 * T * w**2 * np.abs(np.asarray(c)) ** 2 for w, c in coeffs.items())
    return (np.broadcast_to(np.asarray(u_amp, dtype=float), (N,)).copy(),
            np.broadcast_to(np.asarray(E), (N,)).astype(float))


@dataclass(frozen=True, eq=False)
class SteadyState(Result):
    """The end of an amplitude-equation run from a stated initial state (``steady_state``).

    Attributes
    ----------
    model : str
    chain : Chain
    A : complex ndarray (N,)
        The amplitude at ``t_end`` (the steady state when ``status`` is converged).
    n_steps : int
        Accepted steps.
    wall_s : float
        Wall-clock seconds of the integration. A run that was one of a batch of B trajectories on
        the compiled path gets the batch's wall time divided by B (its share, not its own time:
        trajectories of one batch run side by side).
    u_amplitude : ndarray (N,)
        max_t |u_n(t)| of the reconstruction (Eq. "solu_1DOF").
    E_c : ndarray (N,)
        Kinetic energy of Eq. "E_c" per site.
    """

    model: str
    chain: Chain
    A: np.ndarray
    n_steps: int
    wall_s: float
    u_amplitude: np.ndarray
    E_c: np.ndarray

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("A", "u_amplitude", "E_c"):
            object.__setattr__(self, name, read_only(getattr(self, name)))

    @property
    def A_abs(self) -> np.ndarray:
        return np.abs(self.A)

    @property
    def converged(self) -> bool:
        return bool(self.status == "converged")

    @classmethod
    def from_simulation(cls, sim: SimulationResult) -> SteadyState:
        """The state at the end of an amplitude-model ``simulate`` run, as a :class:`SteadyState`
        (status, counters and settings kept; u_amplitude and E_c reconstructed from A(t_end))."""
        A = sim.A_end
        if A is None:
            raise TypeError("SteadyState.from_simulation needs an amplitude-model run, got the lattice")
        terms = str(sim.settings.get("terms", DEFAULT_TERMS))
        u_amp, E_c = amplitude_observables(A, sim.chain, sim.model, terms)
        return cls(model=sim.model, chain=sim.chain, A=A, n_steps=sim.n_steps, wall_s=sim.wall_s,
                   u_amplitude=u_amp, E_c=E_c, status=sim.status, message=sim.message, nfev=sim.nfev,
                   t_end=sim.t_end, settings=sim.settings, provenance=sim.provenance)
