"""The multiple-scales engine of :mod:`.engine` for other resonances of the lattice.

The paper (Section 2) derives the amplitude equations of Eq. "Eq mec normalizada" for the
third superharmonic ``Theta = (1 + eps sigma) / 3`` and remarks (after Eq. "Theta") that the
same treatment applies to other resonances. This module does it with the machinery of
:mod:`.engine` (harmonics as integer pairs ``(p, q)`` for ``p + q Theta``, site symbols for the
neighbours, the slow phase ``E = e^{i sigma T1}``), for a resonance described by

``ratio`` r
    ``Theta = r (1 + eps sigma)``: the free response near the natural frequency 1 is locked to
    ``Theta / r``; a harmonic ``e^{i (p + q Theta) T0}`` is resonant when ``p + q r = 1`` and
    then equals ``e^{i T0} E^{q r}``. Superharmonic: r = 1/3; primary: r = 1; 1/3
    subharmonic: r = 3.
``weak_forcing``
    ``False``: the forcing is O(1) (the paper's "high-excitation hypothesis"), so ``u0`` carries
    the forced part ``Lambda_n e^{i Theta T0}`` with ``Lambda_n = K_n / (2 (Theta^2 - 1))``.
    ``True``: ``K_n = eps k_n`` (possible only at primary resonance, where an O(1) forcing
    would be resonant at O(1)), ``u0 = A_n e^{i T0} + c.c.`` and the forcing enters the O(eps)
    problem as ``+ k_n cos(Theta T0)`` in ``R1`` (``u1'' + u1 = -R1``).

The rotating frame is ``A = B E`` in every case (``B e^{i T0} E = B e^{i Theta t / r}``), so that
Eq. "soliton" generalizes to ``2 i dB/dt + eps G1 + eps^2 G2 = 0`` with ``G1 = S1/E - 2 sigma B``,
``G2 = S2/E``. The order-2 step follows :func:`.engine.derive` line by line (the O(eps)
condition and its T1 derivative eliminate ``dA/dT1`` and ``d2A/dT1^2``); it is provided in site
form (bulk / periodic ends) and in the boundary-correct bond form of :mod:`.engine`, from
which ``derive/codegen.py`` writes into ``equations/resonances_generated.py`` (the order-2 terms of
the runnable models of ``equations/resonances.py``).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from fractions import Fraction

import sympy as sp

from . import engine as en
from .engine import E, Ei, I, Theta, chi_l, chi_nl, s, sigma, site



@dataclass(frozen=True)
class Resonance:
    """A resonance ``Theta = ratio (1 + eps sigma)``; see the module docstring."""

    name: str
    ratio: Fraction
    weak_forcing: bool

    def key_slow_power(self, key: tuple[int, int], target: int = 1):
        """The power of E of a harmonic ``(p, q)`` resonant with ``e^{i target T0}``, else None."""
        p, q = key
        if Fraction(p) + q * self.ratio != target:
            return None
        m = q * self.ratio
        if m.denominator != 1:
            raise en.DerivationError(f"non-integer slow power {m} for harmonic {key}")
        return int(m)


RESONANCES = {
    "superharmonic": Resonance("superharmonic", Fraction(1, 3), False),
    "primary": Resonance("primary", Fraction(1), True),
    "subharmonic": Resonance("subharmonic", Fraction(3), False),
}


def resonance(kind) -> Resonance:
    if isinstance(kind, Resonance):
        return kind
    try:
        return RESONANCES[kind]
    except KeyError:
        raise ValueError(f"unknown resonance {kind!r}; use one of {tuple(RESONANCES)}") from None


# --- resonance-dependent pieces ------------------------------------------------------------------
def resonant(res: Resonance, f: en.Field, target: int = 1) -> sp.Expr:
    """Coefficient of ``e^{i target T0}``: sum over resonant (p, q) of c E^{q r}."""
    out = sp.Integer(0)
    for key, v in f.items():
        m = res.key_slow_power(key, target)
        if m is not None:
            out += v * en.E_power(m)
    return en.reduce_E(out)


def u0(res: Resonance, o: int) -> en.Field:
    """The O(1) solution at site ``n + o``: Eq. "solu_u0" or, with weak forcing, A e^{iT0} + c.c."""
    A, Ab = site("A", o), site("Ab", o)
    f = {(1, 0): A, (-1, 0): Ab}
    if not res.weak_forcing:
        L = site("Lam", o)
        f.update({(0, 1): L, (0, -1): L})
    return f


def lambda_of(K):
    """Lambda = K / (2 (Theta^2 - 1)) (Eq. "Lambda"), for any resonance with O(1) forcing."""
    return K / (2 * (Theta**2 - 1))


@dataclass
class ResonanceDerivation:
    """Results of :func:`derive_resonance` (site n, coupling order alpha); site form."""

    resonance: Resonance
    alpha: int
    order: int
    R1: en.Field = field(repr=False, default_factory=dict)
    S1: sp.Expr = None        # O(eps) secular terms (non-rotating): 2 i A_T1 + S1 = 0
    u1: en.Field = field(repr=False, default_factory=dict)
    P: sp.Expr = None         # S1 / E in the rotating frame (B symbols)
    G1: sp.Expr = None        # P - 2 sigma B
    S2_pieces: dict = field(repr=False, default_factory=dict)
    G2: sp.Expr = None        # rotating-frame order-2 terms (site form), order >= 2 only
    G2_bond: sp.Expr = None   # the same in bond form (neighbours through D^{+-}_k, P kept as a field)
    timings: dict = field(default_factory=dict)


def derive_resonance(kind="primary", alpha: int = 1, order: int = 1) -> ResonanceDerivation:
    """Multiple-scales derivation of the amplitude equation for resonance ``kind``.

    ``kind`` is ``"primary"``, ``"subharmonic"``, ``"superharmonic"`` or a :class:`Resonance`.
    ``order`` 1 gives ``G1`` (Eq. "Seculares_1" analogue); 2 adds ``G2`` (Eq. "Seculares_2").
    For ``"superharmonic"`` the result coincides with :func:`.engine.derive` (tested).
    """
    res = resonance(kind)
    if order not in (1, 2):
        raise ValueError("order must be 1 or 2")
    t0 = time.perf_counter()
    d = ResonanceDerivation(resonance=res, alpha=alpha, order=order)
    mu0, z0 = site("mu"), site("zeta")

    # ---- O(eps): u1'' + u1 = -R1 ---------------------------------------------------------------
    U0 = u0(res, 0)
    cube = en.fmul(en.fmul(U0, U0), U0)
    dU0_dT1 = {(1, 0): site("AT1"), (-1, 0): site("AT1b")}
    terms = [en.fscale(s, cube), en.fscale(2 * z0, en.fD0(U0)), en.fscale(2, en.fD0(dU0_dT1)),
             en.fscale(mu0, U0)]
    for k in range(1, alpha + 1):
        terms.append(en.fscale(chi_l(k), en.fadd(en.fscale(2, u0(res, 0)), en.fscale(-1, u0(res, k)),
                                                  en.fscale(-1, u0(res, -k)))))
    if res.weak_forcing:
        kap = site("kap")
        terms.append({(0, 1): kap / 2, (0, -1): kap / 2})   # + k cos(Theta T0) moved to R1
    R1 = en.fadd(*terms)
    d.R1 = R1
    res1 = resonant(res, R1)
    S1 = sp.expand(res1 - 2 * I * site("AT1"))
    if S1.has(site("AT1")) or S1.has(site("AT1b")):
        raise en.DerivationError("S1 still depends on dA/dT1")
    if en.reduce_E(resonant(res, R1, -1) - en.conj(res1)) != 0:
        raise en.DerivationError("the conjugate resonance is not the conjugate condition")
    d.S1 = S1
    u1 = {}
    for key, v in R1.items():
        if res.key_slow_power(key, 1) is not None or res.key_slow_power(key, -1) is not None:
            continue
        p, q = key
        w = p + q * Theta
        u1[key] = sp.expand(-v / (1 - w**2))
    d.u1 = u1
    P0 = en._no_E(en._rotate(S1) * Ei, "P = S1/E")
    d.P = P0
    d.G1 = sp.expand(P0 - 2 * sigma * site("B"))
    d.timings["order1"] = time.perf_counter() - t0
    if order == 1:
        return d

    # ---- O(eps^2): the secular part of R2 (as in engine.derive) --------------------------------
    t1 = time.perf_counter()
    AT1_0 = sp.expand(I / 2 * S1)
    pieces = {
        "3 s u0^2 u1": resonant(res, en.fscale(3 * s, en.fmul(en.fmul(U0, U0), u1))),
        "2 zeta du0/dT1": sp.expand(2 * z0 * site("AT1")),
        "d2u0/dT1^2": en.D1(AT1_0),
    }
    nl = []
    for k in range(1, alpha + 1):
        for sd in (1, -1):
            Du = en.fadd(U0, en.fscale(-1, u0(res, sd * k)))
            nl.append(en.fscale(chi_nl(k), en.fmul(en.fmul(Du, Du), Du)))
    pieces["chi_nl (u0_n - u0_{n+-k})^3"] = resonant(res, en.fadd(*nl))
    d.S2_pieces = pieces
    S2 = sp.expand(sp.Add(*pieces.values()))
    loc = {site("AT1"): AT1_0, site("AT1b"): en.conj(AT1_0)}
    S2 = en.reduce_E(S2.xreplace(loc))
    rep = {}
    for x in en.site_symbols(S2):
        fam, o = en._INFO[x]
        if fam == "AT1":
            rep[x] = en.shift(AT1_0, o)
        elif fam == "AT1b":
            rep[x] = en.conj(en.shift(AT1_0, o))
    d.G2 = en.reduce_sign(en._no_E(en._rotate(S2.xreplace(rep)) * Ei, "G2"))
    # bond form (boundary-correct, as engine.derive): dA_m/dT1 = i E P_m / 2 with the field P kept
    rep_atom = {}
    for x in en.site_symbols(S2):
        fam, o = en._INFO[x]
        if fam == "AT1":
            rep_atom[x] = I / 2 * E * site("P", o)
        elif fam == "AT1b":
            rep_atom[x] = -I / 2 * Ei * site("Pb", o)
    G2_atom = en._no_E(en._rotate(S2.xreplace(rep_atom)) * Ei, "G2 (bond form)")
    P0_bond = en._to_bond(P0)
    G2_bond = en._to_bond(G2_atom).xreplace({site("P"): P0_bond, site("Pb"): en.conj(P0_bond)})
    d.G2_bond = en.reduce_sign(G2_bond)
    d.timings["order2"] = time.perf_counter() - t1
    d.timings["total"] = time.perf_counter() - t0
    return d


@functools.lru_cache(maxsize=16)
def resonance_derivation(kind="primary", alpha: int = 1, order: int = 1) -> ResonanceDerivation:
    """Cached :func:`derive_resonance`."""
    return derive_resonance(kind, alpha, order)


# --- the hand-written forms (rotating frame, site symbols) ----------------------------------------
def _B(o=0):
    return site("B", o)


def _Bb(o=0):
    return site("Bb", o)


def expected_G1(kind, alpha: int = 1) -> sp.Expr:
    """The order-1 equations written by hand (used by the tests and by ``equations/resonances``).

    primary (K = eps k):
        G1 = k/2 + (2 i zeta + mu - 2 sigma) B +- 3 |B|^2 B + sum_k chi_l^(k) Delta_k{B}
    subharmonic (Theta = 3 (1 + eps sigma)):
        G1 = (2 i zeta + mu - 2 sigma +- 6 Lambda^2) B +- 3 |B|^2 B +- 3 Lambda conj(B)^2
             + sum_k chi_l^(k) Delta_k{B}
    superharmonic: Eq. "Seculares_1" in the rotating frame (the first bracket of Eq. "soliton").
    """
    res = resonance(kind)
    B, Bb = _B(), _Bb()
    mu, z, L = site("mu"), site("zeta"), site("Lam")
    g = (2 * I * z + mu - 2 * sigma) * B + 3 * s * B**2 * Bb
    g += sum((chi_l(k) * en.delta(B, k) for k in range(1, alpha + 1)), sp.Integer(0))
    if res.name == "primary":
        g += site("kap") / 2
    elif res.name == "subharmonic":
        g += 6 * s * L**2 * B + 3 * s * L * Bb**2
    elif res.name == "superharmonic":
        g += 6 * s * L**2 * B + s * L**3
    else:
        raise ValueError(f"no hand-written form for {res.name!r}")
    return sp.expand(g)


def primary_G2_one_dof() -> sp.Expr:
    """The derived order-2 terms of the primary resonance for one oscillator (alpha = 0 part).

    Returned for reference: the classical second-order Duffing primary-resonance corrections,
    written in the site symbols of the engine (B, Bb, kap, mu, zeta, sigma, Theta, s).
    """
    d = resonance_derivation("primary", 1, 2)
    return sp.expand(d.G2.xreplace({chi_l(1): 0, chi_nl(1): 0}))


# --- code generation of the order-2 terms ---------------------------------------------------------
GENERATED_KINDS = ("primary", "subharmonic")
_KAP = sp.Symbol("kap", real=True)

_HEADER = '''{first}"""Order-2 terms of the resonance models (generated; see the first line).

Order-2 terms of the primary-resonance and 1/3-subharmonic amplitude equations derived by
``derive/resonances.py`` (the engine of ``derive/engine.py`` for Theta = r (1 + eps sigma)), in
the rotating frame: 2 i dA/dt + eps G1 + eps^2 G2 = 0.

Plain numpy; boundaries through the bond differences of ``equations/coupling.py``,
D^{+-}_k{X} = X_n - X_{n+-k}, exactly as ``equations/derived.py``. P = G1 + 2 sigma A is the
field of the O(eps) secular terms, so D{P} carries the T1 derivative of the neighbours.

Arguments: A complex (N,) or (N, B); Lam (Lambda_n = K_n / (2 (Theta^2 - 1)), subharmonic),
kap (k_n = K_n / eps, primary), mu, zeta (zeta_eps): per-site arrays or scalars; chi_l, chi_nl
sequences (k = 1..alpha); Theta, sigma floats; sign +1 / -1; boundary "fixed"/"free"/"periodic".
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .coupling import neighbour_difference

ALPHA_DERIVED = {alpha}  # coupling order of the derivation this file was generated from
'''

_TEMPLATE = '''

def P_{kind}(A: Any, Lam: Any, kap: Any, mu: Any, zeta: Any, chi_l: Any, Theta: float, sigma: float, sign: float,
        boundary: str) -> Any:
    """P = S1 / E of the {kind} resonance (rotating frame), i.e. G1 + 2 sigma A."""
    A = np.asarray(A, dtype=complex)
    Lam, kap, mu, zeta = _site(Lam, A), _site(kap, A), _site(mu, A), _site(zeta, A)
    B, Bb = A, A.conj()
''' + en.P_LOOP + '''

def G2_{kind}(A: Any, Lam: Any, kap: Any, mu: Any, zeta: Any, chi_l: Any, chi_nl: Any, Theta: float, sigma: float,
        sign: float, boundary: str) -> Any:
    """eps^2-order terms G2 of the {kind} resonance as derived."""
    A = np.asarray(A, dtype=complex)
    Lam, kap, mu, zeta = _site(Lam, A), _site(kap, A), _site(mu, A), _site(zeta, A)
    B, Bb = A, A.conj()
    P = P_{kind}(A, Lam, kap, mu, zeta, chi_l, Theta, sigma, sign, boundary)
''' + en.G2_LOOP + ''''''


def generated_source(alpha: int = 2) -> str:
    """The text of ``equations/resonances_generated.py`` as derived now."""
    text = _HEADER.replace("{alpha}", str(alpha)).replace("{first}", en.first_line("resonances")) + en.SITE_HELPER
    for kind in GENERATED_KINDS:
        d = resonance_derivation(kind, alpha, 2)
        kap = {site("kap"): _KAP}
        pf = en.bond_form(en.reduce_sign(en._to_bond(d.P)).xreplace(kap), alpha)
        g2 = en.bond_form(d.G2_bond.xreplace(kap), alpha)
        if pf.nl != 0:
            raise en.DerivationError("chi_nl enters at order 1")
        text += en.fill_bond_code(_TEMPLATE.replace("{kind}", kind), pf, g2, label=f"{kind}: ")
    return text
