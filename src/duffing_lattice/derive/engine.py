"""A SymPy multiple-scales engine for the amplitude ("soliton") equations of the paper.

The derivation follows Section 2 of the paper, for one site ``n`` of a chain whose neighbours
are indexed symbols, with site-dependent ``mu_n``, ``zeta_n`` (zeta_eps) and ``K_n`` (hence
``Lambda_n``), linear coupling ``chi_l^(k)`` and nonlinear coupling ``chi_nl^(k)`` to the
``alpha``-th neighbour:

* Eq. "Eq mec normalizada" with ``u = u0 + eps u1 + eps^2 u2``, ``T_j = eps^j t`` gives the
  hierarchy of Eqs. "potencia_0/1/2";
* ``u0 = Lambda_n e^{i Theta T0} + A_n(T1, T2) e^{i T0} + c.c.`` (Eq. "solu_u0") with
  ``Lambda_n = K_n / (2 (Theta^2 - 1))`` (Eq. "Lambda"); the forced part ``Lambda_n
  e^{i Theta T0}`` depends on T0 only (Theta is kept exact, in exponents and denominators);
* resonance ``3 Theta = 1 + eps sigma`` (Eq. "Theta"): a harmonic ``e^{i (p + q Theta) T0}``
  is resonant when ``p + q/3 = 1``, and then ``e^{i (p + q Theta) T0} = e^{i T0} E^{q/3}`` with
  ``E = e^{i sigma T1}`` (this is how the paper writes ``Lambda^3 e^{i T1 sigma}``);
* the O(eps) secular condition ``2 i dA/dT1 + S1 = 0`` (Eq. "Seculares_1"), the particular
  solution u1 with all its harmonics (Eq. "solu_u01"), the O(eps^2) secular condition
  ``2 i dA/dT2 + S2 = 0`` (Eq. "Seculares_2") with ``dA/dT1`` and ``d2A/dT1^2`` eliminated
  through the O(eps) condition and its T1 derivative (``dE/dT1 = i sigma E``);
* restitution (Eq. "restituição") ``dA/dt = eps dA/dT1 + eps^2 dA/dT2`` and the rotating frame
  ``A = B E`` give Eq. "soliton": ``2 i dB/dt + eps G1 + eps^2 G2 = 0`` with
  ``G1 = S1/E - 2 sigma B`` and ``G2 = S2/E`` (E must cancel, which is checked).

Frequencies are tracked as integer pairs ``(p, q)`` for ``p + q Theta`` in dictionaries
{(p, q): coefficient}; no exponentials go through SymPy.

Two forms of the result are produced:

``site`` form
    Everything expanded in the site symbols ``X[n+j]`` (valid in the bulk of the chain and for
    periodic ends): used to compare with the printed equations term by term.
``bond`` form
    Every neighbour value written as ``X[n+-k] = X[n] - D^{+-}_k{X}`` with the bond differences
    ``D^{+-}_k{X} = X_n - X_{n+-k}`` and the T1 derivative of a neighbour kept as the field
    ``P = S1/E`` (the rotating-frame O(eps) secular terms, so that ``dA_m/dT1 = i E P_m / 2``).
    This is the boundary-correct form: ``D`` is ``neighbour_difference`` of
    ``equations/coupling.py`` (fixed ends: X = 0 outside the chain, including Lambda and P;
    free ends: a missing bond contributes nothing), and it is what ``codegen.write_all``
    prints into ``equations/derived.py``.
"""

from __future__ import annotations

import functools
import re
import time
from collections import defaultdict
from dataclasses import dataclass, field
from fractions import Fraction

import sympy as sp


class DerivationError(RuntimeError):
    """An invariant of the multiple-scales derivation does not hold (not stripped by ``python -O``)."""


# --- symbols ------------------------------------------------------------------------------
I = sp.I  # noqa: E741 - the imaginary unit
Theta = sp.Symbol("Theta", positive=True)
sigma = sp.Symbol("sigma", real=True)
s = sp.Symbol("s", real=True)  # the paper's +-, with s**2 = 1
E = sp.Symbol("E")  # e^{i sigma T1}
Ei = sp.Symbol("Ei")  # e^{-i sigma T1} = 1/E, kept as a symbol so that E never enters a denominator

#: families of site symbols; the value is the conjugate family (None for real ones)
FAMILIES = {
    "A": "Ab", "Ab": "A",          # A_n(T1, T2) and its conjugate (non-rotating frame)
    "AT1": "AT1b", "AT1b": "AT1",  # dA_n/dT1 and its conjugate (unknown until eliminated)
    "B": "Bb", "Bb": "B",          # rotating-frame amplitude, A = B E
    "P": "Pb", "Pb": "P",          # rotating-frame S1 = G1 + 2 sigma B as a field
    "Lam": None, "mu": None, "zeta": None,
    "kap": None,                   # weak forcing k_n = K_n / eps (derive/resonances.py, primary resonance)
}
_SYM: dict[tuple[str, int], sp.Symbol] = {}
_INFO: dict[sp.Symbol, tuple[str, int]] = {}


def _offname(o: int) -> str:
    return "n" if o == 0 else (f"n+{o}" if o > 0 else f"n-{-o}")


def site(fam: str, o: int = 0) -> sp.Symbol:
    """The symbol of family ``fam`` at site ``n + o``, e.g. ``Lam[n+1]``."""
    key = (fam, o)
    if key not in _SYM:
        real = FAMILIES[fam] is None
        sym = sp.Symbol(f"{fam}[{_offname(o)}]", real=True) if real else sp.Symbol(f"{fam}[{_offname(o)}]")
        _SYM[key] = sym
        _INFO[sym] = key
    return _SYM[key]


@functools.lru_cache(maxsize=None)
def chi_l(k: int) -> sp.Symbol:
    return sp.Symbol(f"chi_l{k}", real=True)


@functools.lru_cache(maxsize=None)
def chi_nl(k: int) -> sp.Symbol:
    return sp.Symbol(f"chi_nl{k}", real=True)


#: bond-difference atoms D^{side}_k{X} = X_n - X_{n+side k} (bond form)
_BOND: dict[tuple[str, int, int], sp.Symbol] = {}
_BOND_INFO: dict[sp.Symbol, tuple[str, int, int]] = {}


def bond(fam: str, k: int, side: int) -> sp.Symbol:
    key = (fam, k, side)
    if key not in _BOND:
        real = FAMILIES[fam] is None
        name = f"D{'+' if side > 0 else '-'}{k}{{{fam}}}"
        sym = sp.Symbol(name, real=True) if real else sp.Symbol(name)
        _BOND[key] = sym
        _BOND_INFO[sym] = key
    return _BOND[key]


def site_symbols(expr: sp.Expr) -> list[sp.Symbol]:
    return sorted((x for x in expr.free_symbols if x in _INFO), key=lambda x: (_INFO[x][0], _INFO[x][1]))


def shift(expr: sp.Expr, o: int) -> sp.Expr:
    """The expression of site n evaluated at site n + o."""
    if o == 0:
        return expr
    return expr.xreplace({x: site(_INFO[x][0], _INFO[x][1] + o) for x in site_symbols(expr)})


def conj(expr: sp.Expr) -> sp.Expr:
    """Complex conjugate (real symbols stay, complex families swap, E -> 1/E, i -> -i)."""
    rep = {I: -I, E: Ei, Ei: E}
    for x in expr.free_symbols:
        if x in _INFO:
            fam, o = _INFO[x]
            conj = FAMILIES[fam]
            if conj is not None:
                rep[x] = site(conj, o)
        elif x in _BOND_INFO:
            fam, k, sd = _BOND_INFO[x]
            conj = FAMILIES[fam]
            if conj is not None:
                rep[x] = bond(conj, k, sd)
    return expr.xreplace(rep)


def delta(expr: sp.Expr, k: int) -> sp.Expr:
    """Delta_k{X} = 2 X_n - X_{n+k} - X_{n-k} in site symbols (Delta_0 = 0)."""
    if k == 0:
        return sp.Integer(0)
    return 2 * expr - shift(expr, k) - shift(expr, -k)


def reduce_E(expr: sp.Expr) -> sp.Expr:
    """Expand and use E Ei = 1 term by term."""
    expr = sp.expand(expr)
    if not (expr.has(E) and expr.has(Ei)):
        return expr
    out = []
    for t in sp.Add.make_args(expr):
        pw = t.as_powers_dict()
        a, b = pw.get(E, 0), pw.get(Ei, 0)
        if a and b:
            net = a - b
            t = t / (E**a * Ei**b) * (E**net if net >= 0 else Ei**(-net))
        out.append(t)
    return sp.Add(*out)


def E_power(m: int) -> sp.Expr:
    return E**m if m >= 0 else Ei**(-m)


def reduce_sign(expr: sp.Expr) -> sp.Expr:
    """Use s**2 = 1 (s = +-1)."""
    expr = sp.expand(expr)
    if not expr.has(s):
        return expr
    e1, e2 = expr.subs(s, 1), expr.subs(s, -1)
    return sp.expand((e1 + e2) / 2 + s * (e1 - e2) / 2)


# --- harmonic fields {(p, q): coefficient} ----------------------------------------------------
Field = dict


def fadd(*fs: Field) -> Field:
    out: dict = defaultdict(lambda: sp.Integer(0))
    for f in fs:
        for k, v in f.items():
            out[k] = out[k] + v
    return {k: sp.expand(v) for k, v in out.items() if v != 0}


def fscale(c, f: Field) -> Field:
    return {k: sp.expand(c * v) for k, v in f.items()}


def fmul(f: Field, g: Field) -> Field:
    out: dict = defaultdict(list)
    for (p1, q1), v1 in f.items():
        for (p2, q2), v2 in g.items():
            out[(p1 + p2, q1 + q2)].append(v1 * v2)
    res = {}
    for k, vs in out.items():
        v = sp.expand(sp.Add(*vs))
        if v != 0:
            res[k] = v
    return res


def fconj(f: Field) -> Field:
    return {(-p, -q): conj(v) for (p, q), v in f.items()}


def fD0(f: Field) -> Field:
    """d/dT0 of sum c e^{i (p + q Theta) T0}."""
    return {(p, q): sp.expand(I * (p + q * Theta) * v) for (p, q), v in f.items() if p + q * Theta != 0}


def D1(expr: sp.Expr) -> sp.Expr:
    """d/dT1 by the chain rule: dA/dT1 = AT1, dE/dT1 = i sigma E (Lambda, mu, zeta constant)."""
    out = sp.Integer(0)
    for x in sorted(expr.free_symbols, key=str):
        if x == E:
            out += sp.diff(expr, E) * I * sigma * E
        elif x == Ei:
            out += sp.diff(expr, Ei) * (-I) * sigma * Ei
        elif x in _INFO:
            fam, o = _INFO[x]
            if fam in ("A", "Ab"):
                out += sp.diff(expr, x) * site("AT1" if fam == "A" else "AT1b", o)
            elif fam in ("AT1", "AT1b", "B", "Bb", "P", "Pb"):
                raise ValueError(f"D1 of {x} is not defined; substitute it first")
    return reduce_E(out)


def fD1(f: Field) -> Field:
    return {k: D1(v) for k, v in f.items()}


def is_resonant(key: tuple[int, int]) -> bool:
    p, q = key
    return Fraction(p) + Fraction(q, 3) == 1


def resonant(f: Field) -> sp.Expr:
    """Coefficient of e^{i T0}: sum over p + q/3 = 1 of c E^{q/3}."""
    out = sp.Integer(0)
    for (p, q), v in f.items():
        if is_resonant((p, q)):
            out += v * E_power(q // 3)
    return reduce_E(out)


def u0(o: int) -> Field:
    """Eq. "solu_u0" at site n + o."""
    L, A, Ab = site("Lam", o), site("A", o), site("Ab", o)
    return {(0, 1): L, (0, -1): L, (1, 0): A, (-1, 0): Ab}


def coupling_sum(fn, alpha: int) -> Field:
    """sum_k chi_l^(k) (2 X_n - X_{n+k} - X_{n-k}) for a field-valued ``fn(o)``."""
    terms = []
    for k in range(1, alpha + 1):
        terms.append(fscale(chi_l(k), fadd(fscale(2, fn(0)), fscale(-1, fn(k)), fscale(-1, fn(-k)))))
    return fadd(*terms)


# --- the derivation ---------------------------------------------------------------------------
@dataclass
class Derivation:
    """All intermediate and final results of one derivation (site n, coupling order alpha)."""

    alpha: int
    R1: Field = field(repr=False, default_factory=dict)
    S1: sp.Expr = None            # O(eps) secular terms (non-rotating): 2 i A_T1 + S1 = 0
    u1: Field = field(repr=False, default_factory=dict)   # particular solution, all harmonics
    S2_atoms: sp.Expr = None      # O(eps^2) secular terms with AT1 symbols not yet eliminated
    S2_pieces: dict = field(repr=False, default_factory=dict)  # S2 split by origin
    P: sp.Expr = None             # rotating-frame S1 / E at site n (in B symbols)
    G1: sp.Expr = None            # rotating-frame order-1 terms, site form
    G2_site: sp.Expr = None       # rotating-frame order-2 terms, fully expanded, site form
    G2_bond: sp.Expr = None       # rotating-frame order-2 terms, bond form (local + D atoms)
    G1_bond: sp.Expr = None
    timings: dict = field(default_factory=dict)


def _rotate(expr: sp.Expr) -> sp.Expr:
    """A = B E (and conjugates) in every site symbol."""
    rep = {}
    for x in site_symbols(expr):
        fam, o = _INFO[x]
        if fam == "A":
            rep[x] = site("B", o) * E
        elif fam == "Ab":
            rep[x] = site("Bb", o) * Ei
    return expr.xreplace(rep)


def _no_E(expr: sp.Expr, what: str) -> sp.Expr:
    expr = reduce_E(expr)
    if expr.has(E) or expr.has(Ei):
        raise DerivationError(f"{what}: the slow phase E = e^(i sigma T1) does not cancel")
    return expr


def _to_bond(expr: sp.Expr, fams=("B", "Bb", "Lam", "P", "Pb")) -> sp.Expr:
    """X[n+-k] -> X[n] - D^{+-}_k{X}: bond differences instead of neighbour values."""
    rep = {}
    for x in site_symbols(expr):
        fam, o = _INFO[x]
        if o != 0:
            if fam not in fams:
                raise DerivationError(f"neighbour value {x} has no bond form")
            rep[x] = site(fam, 0) - bond(fam, abs(o), 1 if o > 0 else -1)
    return sp.expand(expr.xreplace(rep))


def derive(alpha: int = 2) -> Derivation:
    """Run the multiple-scales derivation for coupling order ``alpha`` (>= 1)."""
    t0 = time.perf_counter()
    d = Derivation(alpha=alpha)
    mu0, z0 = site("mu"), site("zeta")

    # ---- O(eps), Eq. "potencia_1": u1'' + u1 = -R1 ---------------------------------------
    U0 = u0(0)
    cube = fmul(fmul(U0, U0), U0)
    dU0_dT1 = {(1, 0): site("AT1"), (-1, 0): site("AT1b")}
    R1 = fadd(fscale(s, cube), fscale(2 * z0, fD0(U0)), fscale(2, fD0(dU0_dT1)), fscale(mu0, U0),
              coupling_sum(u0, alpha))
    d.R1 = R1
    res1 = resonant(R1)
    S1 = sp.expand(res1 - 2 * I * site("AT1"))
    if S1.has(site("AT1")) or S1.has(site("AT1b")):
        raise DerivationError("S1 still depends on dA/dT1")
    # the conjugate resonance (p + q/3 = -1) must be the conjugate condition
    resm = sp.Integer(0)
    for (p, q), v in R1.items():
        if Fraction(p) + Fraction(q, 3) == -1:
            resm += v * E_power(q // 3)
    if reduce_E(resm - conj(res1)) != 0:
        raise DerivationError("the conjugate resonance is not the conjugate of the O(eps) secular condition")
    d.S1 = S1

    u1 = {}
    for (p, q), v in R1.items():
        if is_resonant((p, q)) or Fraction(p) + Fraction(q, 3) == -1:
            continue
        w = p + q * Theta
        u1[(p, q)] = sp.expand(-v / (1 - w**2))
    if any(is_resonant(k) for k in u1):
        raise DerivationError("u1 has a resonant harmonic")
    d.u1 = u1
    d.timings["order1"] = time.perf_counter() - t0

    # ---- O(eps^2), Eq. "potencia_2": u2'' + u2 = -R2 --------------------------------------
    # R2 = 3 s u0^2 u1 + 2 zeta du0/dT1 + 2 zeta du1/dT0 + mu u1 + d2u0/dT1^2 + 2 d2u0/dT2dT0
    #      + 2 d2u1/dT1dT0 + sum chi_l Delta_k{u1} + sum chi_nl [(u0_n - u0_{n+k})^3 + ...].
    # The terms linear in u1 (2 zeta du1/dT0, mu u1, 2 d2u1/dT1dT0, chi_l Delta_k{u1}) keep the
    # harmonics of u1 (d/dT1 only brings slow factors E), none of which is resonant (checked
    # above): they have no secular part.
    t1 = time.perf_counter()
    AT1_0 = sp.expand(I / 2 * S1)            # dA_n/dT1 from 2 i A_T1 + S1 = 0
    pieces = {}
    pieces["3 s u0^2 u1"] = resonant(fscale(3 * s, fmul(fmul(U0, U0), u1)))
    pieces["2 zeta du0/dT1"] = sp.expand(2 * z0 * site("AT1"))
    pieces["d2u0/dT1^2"] = D1(AT1_0)          # contains AT1 at n and n+-k, AT1b at n
    nl = []
    for k in range(1, alpha + 1):
        for sd in (1, -1):
            Du = fadd(U0, fscale(-1, u0(sd * k)))
            nl.append(fscale(chi_nl(k), fmul(fmul(Du, Du), Du)))
    pieces["chi_nl (u0_n - u0_{n+-k})^3"] = resonant(fadd(*nl))
    S2_atoms = sp.expand(sp.Add(*pieces.values()))
    d.S2_atoms, d.S2_pieces = S2_atoms, pieces
    d.timings["order2"] = time.perf_counter() - t1

    # ---- elimination of T1 derivatives, restitution and rotating frame ---------------------
    t2 = time.perf_counter()
    loc = {site("AT1"): AT1_0, site("AT1b"): conj(AT1_0)}
    S2_loc = reduce_E(S2_atoms.xreplace(loc))   # AT1 at neighbours remain
    P0 = _no_E(_rotate(S1) * Ei, "P = S1/E")
    d.P = P0
    d.G1 = sp.expand(P0 - 2 * sigma * site("B"))

    nbr = sorted((x for x in site_symbols(S2_loc) if _INFO[x][0] in ("AT1", "AT1b")), key=str)
    # site form: dA_m/dT1 = i S1_m / 2 at every neighbour m
    rep_site = {}
    for x in nbr:
        fam, o = _INFO[x]
        rep_site[x] = shift(AT1_0, o) if fam == "AT1" else conj(shift(AT1_0, o))
    G2_site = _no_E(_rotate(S2_loc.xreplace(rep_site)) * Ei, "G2 (site form)")
    d.G2_site = reduce_sign(G2_site)
    # bond form: dA_m/dT1 = i E P_m / 2 with the field P kept
    rep_atom = {}
    for x in nbr:
        fam, o = _INFO[x]
        rep_atom[x] = I / 2 * E * site("P", o) if fam == "AT1" else -I / 2 * Ei * site("Pb", o)
    G2_atom = _no_E(_rotate(S2_loc.xreplace(rep_atom)) * Ei, "G2 (bond form)")
    # P_{n+-k} -> P_n - D^{+-}_k{P}, then P_n -> its local expression: only D{P} remains
    P0_bond = _to_bond(P0)
    G2_bond = _to_bond(G2_atom).xreplace({site("P"): P0_bond, site("Pb"): conj(P0_bond)})
    d.G2_bond = reduce_sign(G2_bond)
    d.G1_bond = reduce_sign(_to_bond(d.G1))
    d.timings["elimination"] = time.perf_counter() - t2
    d.timings["total"] = time.perf_counter() - t0
    return d


@functools.lru_cache(maxsize=4)
def derivation(alpha: int = 2) -> Derivation:
    """Cached :func:`derive`."""
    return derive(alpha)


# --- canonical forms --------------------------------------------------------------------------
def collect_terms(expr: sp.Expr, gens=None) -> dict:
    """{monomial in the non-Theta symbols: coefficient (a rational function of Theta, with i)}."""
    expr = reduce_sign(expr)
    if gens is None:
        gens = sorted(expr.free_symbols - {Theta}, key=str)
    out: dict = defaultdict(lambda: sp.Integer(0))
    for t in sp.Add.make_args(expr):
        c, m = t.as_independent(*gens, as_Add=False)
        out[m] += c
    res = {}
    for m, c in out.items():
        c = sp.factor(sp.cancel(sp.together(c)))
        if c != 0:
            res[m] = c
    return res


def is_zero(expr: sp.Expr) -> bool:
    return not collect_terms(expr)


def tidy(expr: sp.Expr, gens=None) -> sp.Expr:
    """A readable form: terms collected by monomial, coefficients factored in Theta."""
    return sp.Add(*[c * m for m, c in collect_terms(expr, gens).items()])


# --- the bond-form structure used by the generated code ----------------------------------------
@dataclass
class BondForm:
    """G = local + sum_k chi_l^(k) sum_side lin(D^side_k) + sum_k chi_nl^(k) sum_side nl(D^side_k).

    Expressions in plain symbols (``B``, ``Bb``, ``Lam``, ``mu``, ``zeta``, ``P``, ``Pb``, bond
    differences ``dB``, ``dBb``, ``dLam``, ``dP`` of one bond, ``Theta``, ``sigma``, ``sign``).
    """

    local: sp.Expr
    lin: sp.Expr
    nl: sp.Expr


PLAIN = {name: sp.Symbol(name) for name in ("B", "Bb", "P", "Pb", "dB", "dBb", "dP", "dPb")}
PLAIN.update({name: sp.Symbol(name, real=True) for name in ("Lam", "mu", "zeta", "dLam", "sign")})


def _plain_map(k: int, side: int) -> dict:
    rep = {site(f): PLAIN[f] for f in ("B", "Bb", "P", "Pb")}
    rep.update({site("Lam"): PLAIN["Lam"], site("mu"): PLAIN["mu"], site("zeta"): PLAIN["zeta"], s: PLAIN["sign"]})
    for f in ("B", "Bb", "P", "Pb", "Lam"):
        rep[bond(f, k, side)] = PLAIN["d" + f]
    return rep


def bond_form(expr: sp.Expr, alpha: int) -> BondForm:
    """Split a bond-form expression into local, per-bond chi_l and per-bond chi_nl parts.

    Checks that each coupling term involves only its own bond and that every bond
    (k = 1..alpha, both sides) carries the same expression, so that the code generated from
    bond (k=1, +) holds for any alpha and both sides.
    """
    expr = sp.expand(expr)
    chis_l = [chi_l(k) for k in range(1, alpha + 1)]
    chis_nl = [chi_nl(k) for k in range(1, alpha + 1)]
    allchi = chis_l + chis_nl
    local = sp.Integer(0)
    parts: dict = defaultdict(lambda: sp.Integer(0))
    for t in sp.Add.make_args(expr):
        deg = [sp.degree(t, c) for c in allchi]
        if sum(deg) == 0:
            local += t
        elif sum(deg) == 1:
            i = deg.index(1)
            parts[("l" if i < alpha else "nl", (i % alpha) + 1)] += t / allchi[i]
        else:
            raise DerivationError(f"coupling term {t} is not linear in one chi")
    if local.free_symbols & set(_BOND_INFO):
        raise DerivationError("local part depends on bond differences")
    out = {}
    for kind in ("l", "nl"):
        ref = None
        for k in range(1, alpha + 1):
            part = sp.expand(parts.get((kind, k), sp.Integer(0)))
            by_side = {1: sp.Integer(0), -1: sp.Integer(0)}
            for t in sp.Add.make_args(part):
                if t == 0:
                    continue
                sides = {_BOND_INFO[x][2] for x in t.free_symbols if x in _BOND_INFO}
                ks = {_BOND_INFO[x][1] for x in t.free_symbols if x in _BOND_INFO}
                if len(sides) != 1 or ks != {k}:
                    raise DerivationError(f"chi_{kind}{k} term {t} does not belong to one bond of order {k}")
                by_side[sides.pop()] += t
            for sd in (1, -1):
                plain = sp.expand(by_side[sd].xreplace(_plain_map(k, sd)))
                if ref is None:
                    ref = plain
                elif sp.expand(plain - ref) != 0:
                    raise DerivationError(f"chi_{kind} bond (k={k}, side={sd}) differs from bond (1, +)")
        out[kind] = ref if ref is not None else sp.Integer(0)
    return BondForm(local=sp.expand(local.xreplace(_plain_map(1, 1))), lin=out["l"], nl=out["nl"])


# --- code generation --------------------------------------------------------------------------
def _py(expr: sp.Expr) -> str:
    from sympy.printing.pycode import PythonCodePrinter

    class _P(PythonCodePrinter):
        def _print_ImaginaryUnit(self, e):
            return "1j"

        def _print_Rational(self, e):
            return f"({e.p}/{e.q})" if e.q != 1 else str(e.p)

        def _print_Pow(self, e, rational=False):
            base, ex = e.as_base_exp()
            if ex.is_Integer and ex > 0:
                b = self.parenthesize(base, sp.printing.precedence.PRECEDENCE["Pow"])
                return f"{b}**{ex}"
            return super()._print_Pow(e, rational=rational)

    return _P({"standard": "python3"}).doprint(expr)


def _collected_code(expr: sp.Expr, state: list, indent: str, target: str) -> list[str]:
    """Lines ``target += (coefficient) * monomial`` with expr collected in the state symbols."""
    expr = reduce_sign(expr.xreplace({PLAIN["sign"]: s})).xreplace({s: PLAIN["sign"]})
    expr = sp.expand(expr)
    groups: dict = defaultdict(lambda: sp.Integer(0))
    for t in sp.Add.make_args(expr):
        if t == 0:
            continue
        c, m = t.as_independent(*state, as_Add=False)
        groups[m] += c
    lines = []
    for m in sorted(groups, key=lambda m: (sp.Poly(m, *state).total_degree(), str(m))):
        c = sp.factor(sp.cancel(sp.together(groups[m])))
        if c == 0:
            continue
        cstr = _py(c)
        lines.append(f"{indent}# {m}")
        if m == 1:
            lines.append(f"{indent}{target} = {target} + ({cstr})")
        else:
            lines.append(f"{indent}{target} = {target} + ({cstr}) * {_py(m)}")
    return lines


#: Loop bodies shared by every generated module (this one and derive/resonances.py).
P_LOOP = '''    out = np.zeros_like(A)
{P_local}
    for k, chi in enumerate(chi_l, start=1):
        if chi == 0.0:
            continue
        for side in (1, -1):
            dB = neighbour_difference(B, k, boundary, side)
            acc = np.zeros_like(A)
{P_lin}
            out = out + chi * acc
    return out
'''

G2_LOOP = '''    out = np.zeros_like(A)
{G2_local}
    for k, chi in enumerate(chi_l, start=1):
        if chi == 0.0:
            continue
        for side in (1, -1):
            dB = neighbour_difference(B, k, boundary, side)
            dBb = dB.conj()
            dLam = neighbour_difference(Lam, k, boundary, side)
            dP = neighbour_difference(P, k, boundary, side)
            acc = np.zeros_like(A)
{G2_lin}
            out = out + chi * acc
    for k, chi in enumerate(chi_nl, start=1):
        if chi == 0.0:
            continue
        for side in (1, -1):
            dB = neighbour_difference(B, k, boundary, side)
            dBb = dB.conj()
            dLam = neighbour_difference(Lam, k, boundary, side)
            acc = np.zeros_like(A)
{G2_nl}
            out = out + chi * acc
    return out
'''

def fill_bond_code(text: str, pf: BondForm, g2: BondForm, label: str = "") -> str:
    """Fill the {P_local} ... {G2_nl} slots of a code template with the bond-form expressions.

    Checks first that the order-2 terms involve P only through the bond differences D{P} (the
    T1 derivatives of the neighbours), which is what the generated loops provide.
    """
    st = [PLAIN[x] for x in ("B", "Bb", "P", "Pb", "dB", "dBb", "dP", "dPb", "dLam")]
    for name, ex in (("G2 local", g2.local), ("G2 chi_nl", g2.nl), ("G2 chi_l", g2.lin)):
        bad = [PLAIN[x] for x in ("P", "Pb", "dPb")] + ([] if name == "G2 chi_l" else [PLAIN["dP"]])
        if any(ex.has(x) for x in bad):
            raise DerivationError(f"{label}{name} depends on P beyond the bond differences D{{P}}")

    def code(e, ind, tgt):
        return "\n".join(_collected_code(e, st, ind, tgt)) or f"{ind}pass"
    for slot, e, ind, tgt in (("P_local", pf.local, "    ", "out"), ("P_lin", pf.lin, "            ", "acc"),
                              ("G2_local", g2.local, "    ", "out"), ("G2_lin", g2.lin, "            ", "acc"),
                              ("G2_nl", g2.nl, "            ", "acc")):
        text = text.replace("{" + slot + "}", code(e, ind, tgt))
    return _drop_unused(text)


def _drop_unused(text: str) -> str:
    """Remove the bond differences a loop computes but never uses (generated code stays ruff-clean)."""
    out: list[str] = []
    blocks = re.split(r"(?m)^(?=    for k, chi in enumerate)|^(?=def )|^(?=    return )", text)
    for block in blocks:
        lines = block.split("\n")
        keep = []
        for i, line in enumerate(lines):
            m = re.match(r"^\s+(d\w+) = ", line)
            if m and not any(re.search(rf"\b{m.group(1)}\b", other) for j, other in enumerate(lines) if j != i):
                continue
            keep.append(line)
        out.append("\n".join(keep))
    return "".join(out)


#: How to regenerate every generated module (:mod:`.codegen`).
REGENERATE = "python -m duffing_lattice.derive.codegen"


#: The per-site broadcast helper that every generated numpy module defines (codegen, resonances).
SITE_HELPER = '''

def _site(X: Any, A: Any) -> Any:
    X = np.asarray(X, dtype=float)
    if X.ndim == 0:
        X = np.full(A.shape[0], float(X))
    if A.ndim == 2 and X.ndim == 1:
        X = X[:, None]
    return X
'''


def first_line(generator: str) -> str:
    """The first line of every generated file."""
    return f"# Generated by duffing_lattice.derive.{generator}; do not edit. Regenerate with: {REGENERATE}\n"
