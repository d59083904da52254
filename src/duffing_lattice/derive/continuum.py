"""The continuum limit of the derived amplitude equation (Section "Continuity Hypothesis").

Following Eqs. "continuidade"--"continuidade3", the derived Eq. "soliton" (site form of
:func:`.engine.derivation`, the superharmonic case) is taken with alpha = 1, chi_nl = 0,
mu = 0 and uniform Lambda, zeta (as the paper does), and every neighbour value is expanded in
the spacing ``h = Delta s``:

    A_{n+j} -> A(s + j h) = A + j h A_s + (j h)^2 / 2 A_ss + O(h^3)

(``j = +-1, +-2``: the order-2 terms reach the second neighbours through the T1 derivative of
the first ones). Products are expanded and truncated at h^2; the h^1 part cancels (checked).

The paper writes the result for ``Phi = conj(A)`` (below Eq. "solitonCONTINUO"): conjugating
``2 i A_t + eps G1 + eps^2 G2 = 0`` gives ``2 i Phi_t - eps C1 - eps^2 C2 = 0`` with
``C = G`` evaluated at ``A -> Phi`` and ``i -> -i``. :func:`continuum_limit` returns C1, C2 and a
term-by-term comparison with the printed brackets of Eq. "solitonCONTINUO", in which the
``L-bar_i`` are read as the conjugates of the appendix ``L_i`` at mu = 0 (the reading under which
the printed first-order bracket, ``-2 i zeta Phi``, is the conjugate one).

Symbols: ``Phi``, ``Phi_s``, ``Phi_ss`` and ``Phib``, ``Phib_s``, ``Phib_ss`` for Phi, its s
derivatives and their conjugates; ``h`` for Delta s; ``Lam``, ``zeta``, ``chi_l``, ``sigma``,
``Theta``, ``s`` (the +-).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import sympy as sp

from . import engine as en
from .engine import I, Theta, s, sigma, site

h = sp.Symbol("h", positive=True)          # Delta s
Lam = sp.Symbol("Lam", real=True)
zeta = sp.Symbol("zeta", real=True)
chi = sp.Symbol("chi_l", real=True)
PHI = sp.symbols("Phi Phi_s Phi_ss")
PHIB = sp.symbols("Phib Phib_s Phib_ss")
#: the amplitude A = conj(Phi) and its derivatives (the engine's rotating-frame B)
AS = sp.symbols("A A_s A_ss")
ABS = sp.symbols("Ab Ab_s Ab_ss")


def ds(expr: sp.Expr) -> sp.Expr:
    """d/ds of a polynomial in Phi, Phib and their first derivative (A, Ab likewise)."""
    out = sp.Integer(0)
    for fam in (PHI, PHIB, AS, ABS):
        for k in range(len(fam) - 1):
            out += sp.diff(expr, fam[k]) * fam[k + 1]
        if expr.has(fam[-1]):
            raise ValueError("third derivatives are not represented")
    return sp.expand(out)


def _to_continuum(expr: sp.Expr, max_order: int = 2) -> sp.Expr:
    """Site symbols -> Taylor expansions in h, uniform parameters, truncated at h^max_order."""
    rep = {}
    for x in en.site_symbols(expr):
        fam, o = en._INFO[x]
        if fam in ("B", "Bb"):
            F = AS if fam == "B" else ABS
            rep[x] = F[0] + o * h * F[1] + (o * h)**2 / 2 * F[2]
        elif fam == "Lam":
            rep[x] = Lam
        elif fam == "zeta":
            rep[x] = zeta
        elif fam == "mu":
            rep[x] = 0
        else:
            raise en.DerivationError(f"unexpected site symbol {x}")
    rep.update({en.chi_l(1): chi, en.chi_nl(1): 0})
    e = sp.expand(expr.xreplace(rep))
    by_power: dict = {}
    for t in sp.Add.make_args(e):
        c, k = t.as_coeff_exponent(h)
        by_power.setdefault(int(k), []).append(c)
    odd = sp.cancel(sp.together(sp.Add(*by_power.get(1, []))))
    if odd != 0:
        raise en.DerivationError(f"odd h^1 terms survive: {odd}")
    out = [sp.Add(*cs) * h**k for k, cs in by_power.items() if k <= max_order]
    return sp.expand(sp.Add(*out))


def to_phi(expr: sp.Expr) -> sp.Expr:
    """C = G at A -> Phi, i -> -i (the conjugate equation written for Phi = conj(A))."""
    rep = dict(zip(AS, PHI, strict=True))
    rep.update(dict(zip(ABS, PHIB, strict=True)))
    rep[I] = -I
    return sp.expand(expr.xreplace(rep))


# --- the printed Eq. "solitonCONTINUO" -------------------------------------------------------------
def _L_bar():
    """conj of the appendix L_i at mu = 0 (see the module docstring)."""
    T = Theta
    L1 = 3 * Lam**3 * (T**2 - 3 * T + 18) / (4 * T * (T - 3))
    L2 = -3 * Lam**5 * (T**2 - 7) / (2 * (T**2 - 1)) + s * (
        I * Lam**3 * zeta * (T**2 + 12 * T - 1) / (2 * (T**2 - 1)) - Lam**3 * sigma / 2)
    L3 = -3 * Lam**3 * (T**2 - 19) / (2 * (T**2 - 1))
    L4 = -9 * Lam**4 * (2 * T**2 - 11) / (2 * (T**2 - 1)) - zeta**2
    L5 = -9 * Lam**2 * (T**4 - 22 * T**2 + 69) / ((T**2 - 9) * (T**2 - 1)) + s * (-3 * I * zeta)
    return [sp.expand(x.xreplace({I: -I})) for x in (L1, L2, L3, L4, L5)]


def printed_terms() -> tuple[dict, dict]:
    """The printed brackets of Eq. "solitonCONTINUO" as {name: expression}: (eps, eps^2)."""
    P, Ps, Pss = PHI
    Pb, Pbs, Pbss = PHIB
    a2 = P * Pb
    L1, L2, L3, L4, L5 = _L_bar()
    first = {
        "+-Lambda^3": s * Lam**3,
        "+-6 Lambda^2 Phi": 6 * s * Lam**2 * P,
        "-2 sigma Phi": -2 * sigma * P,
        "-2 i zeta Phi": -2 * I * zeta * P,
        "+-3 |Phi|^2 Phi": 3 * s * a2 * P,
        "-chi_l Ds^2/2 Phi_ss": -chi * h**2 / 2 * Pss,
    }
    second = {
        "L1bar Phi^2": L1 * P**2,
        "L2bar": L2,
        "L3bar |Phi|^2": L3 * a2,
        "L4bar Phi": L4 * P,
        "L5bar |Phi|^2 Phi": L5 * a2 * P,
        "-15/8 |Phi|^4 Phi": -sp.Rational(15, 8) * a2**2 * P,
        "chi_l^2 3 Ds^2/4 Phi_ss": chi**2 * 3 * h**2 / 4 * Pss,
        "+-3 chi_l Ds^2 Lambda^2 Phi_ss": 3 * s * chi * h**2 * Lam**2 * Pss,
        "+-3 chi_l Ds^2 (-1/4) Phi^2 Phib_ss": 3 * s * chi * h**2 * (-sp.Rational(1, 4)) * P**2 * Pbss,
        "+-3 chi_l Ds^2 (1/4) (Phi |Phi|^2)_ss": 3 * s * chi * h**2 * sp.Rational(1, 4) * ds(ds(P * a2)),
        "+-3 chi_l Ds^2 (1/2) |Phi|^2 Phi_ss": 3 * s * chi * h**2 * sp.Rational(1, 2) * a2 * Pss,
    }
    return {k: sp.expand(v) for k, v in first.items()}, {k: sp.expand(v) for k, v in second.items()}


# --- comparison ----------------------------------------------------------------------------------
_GENS = tuple(PHI) + tuple(PHIB) + (h, chi, Lam, zeta, sigma, s)


class Row(NamedTuple):
    order: str        # "eps" or "eps^2"
    monomial: str     # monomial in Phi, its derivatives, h, chi_l, Lambda, zeta, sigma, +-
    derived: str      # its coefficient (function of Theta) in the derived equation
    printed: str      # its coefficient in the printed Eq. "solitonCONTINUO"
    printed_terms: str  # which printed terms contribute to it
    verdict: str      # "matches" / "differs" / "missing in print" / "differs (absent from the derived equation)"


def _collect(expr: sp.Expr) -> dict:
    """{monomial: coefficient}, with +- and Theta kept in the coefficient only for Theta."""
    expr = en.reduce_sign(expr)
    out: dict = {}
    for t in sp.Add.make_args(sp.expand(expr)):
        if t == 0:
            continue
        c, m = t.as_independent(*_GENS, as_Add=False)
        out[m] = out.get(m, sp.Integer(0)) + c
    return {m: sp.factor(sp.cancel(c)) for m, c in out.items() if sp.cancel(c) != 0}


def _degree(m: sp.Expr) -> int:
    return sum(int(e) for b, e in m.as_powers_dict().items() if b in _GENS)


def tidy(expr: sp.Expr) -> sp.Expr:
    """Collected by monomial, each coefficient factored in Theta."""
    return sp.Add(*[c * m for m, c in _collect(expr).items()])


def compare(derived: sp.Expr, printed: dict, order: str) -> list[Row]:
    dc = _collect(derived)
    pc = _collect(sp.Add(*printed.values()))
    contrib: dict = {}
    for name, e in printed.items():
        for m in _collect(e):
            contrib.setdefault(m, []).append(name)
    rows = []
    for m in sorted(set(dc) | set(pc) | set(contrib), key=lambda m: (_degree(m), str(m))):
        d, p = dc.get(m, sp.Integer(0)), pc.get(m, sp.Integer(0))
        if m in contrib and p == 0:
            verdict = "matches" if d == 0 else "differs"
        elif m not in contrib:
            verdict = "missing in print"
        elif d == 0:
            verdict = "differs (absent from the derived equation)"
        else:
            verdict = "matches" if sp.cancel(d - p) == 0 else "differs"
        rows.append(Row(order, str(m), str(d), str(p), ", ".join(contrib.get(m, [])), verdict))
    return rows


@dataclass
class ContinuumLimit:
    """Result of :func:`continuum_limit`."""

    order: int
    G1: sp.Expr               # A form: 2 i A_t + eps G1 + eps^2 G2 = 0 (truncated at h^2)
    G2: sp.Expr
    C1: sp.Expr               # Phi form: 2 i Phi_t - eps C1 - eps^2 C2 = 0
    C2: sp.Expr
    expr: sp.Expr             # 2 i Phi_t - eps C1 - eps^2 C2 with Phi = Phi(s, t) (a PDE)
    table: list = field(default_factory=list)

    def differing(self) -> list[Row]:
        return [r for r in self.table if r.verdict != "matches"]

    def format_table(self) -> str:
        w = (6, 34, 44, 44, 9)
        lines = [f"{'order':{w[0]}} {'monomial':{w[1]}} {'derived':{w[2]}} {'printed':{w[3]}} verdict / printed terms"]
        for r in self.table:
            lines.append(f"{r.order:{w[0]}} {r.monomial:{w[1]}} {r.derived:{w[2]}} {r.printed:{w[3]}} "
                         f"{r.verdict} [{r.printed_terms}]")
        return "\n".join(lines)


def pde(C1: sp.Expr, C2: sp.Expr | None = None) -> sp.Expr:
    """``2 i Phi_t - eps C1 - eps^2 C2`` with Phi = Phi(s, t) and sympy derivatives."""
    x, t, eps = sp.symbols("s t epsilon", real=True)
    F = sp.Function("Phi")(x, t)
    Fb = sp.conjugate(F)
    rep = {PHI[0]: F, PHI[1]: F.diff(x), PHI[2]: F.diff(x, 2),
           PHIB[0]: Fb, PHIB[1]: sp.Derivative(Fb, x), PHIB[2]: sp.Derivative(Fb, (x, 2)),
           h: sp.Symbol("Delta_s", positive=True)}
    out = 2 * I * F.diff(t) - eps * C1.xreplace(rep)
    if C2 is not None:
        out -= eps**2 * C2.xreplace(rep)
    return out


def continuum_limit(order: int = 2) -> ContinuumLimit:
    """The derived equation in the continuum limit and its comparison with Eq. "solitonCONTINUO"."""
    if order not in (1, 2):
        raise ValueError("order must be 1 or 2")
    d = en.derivation(1)
    G1 = _to_continuum(d.G1.xreplace({site("mu"): 0}))
    G2 = _to_continuum(d.G2_site) if order == 2 else sp.Integer(0)
    C1, C2 = tidy(to_phi(G1)), tidy(to_phi(G2))
    p1, p2 = printed_terms()
    table = compare(C1, p1, "eps")
    if order == 2:
        table += compare(C2, p2, "eps^2")
    return ContinuumLimit(order=order, G1=G1, G2=G2, C1=C1, C2=C2,
                          expr=pde(C1, C2 if order == 2 else None), table=table)


def classical_nls() -> sp.Expr:
    """C1 of the classical damped driven NLS for Phi: sign Lambda^3 + (6 sign Lambda^2 - 2 sigma
    - 2 i zeta) Phi + 3 sign |Phi|^2 Phi - chi_l Ds^2 Phi_ss (Delta_1 -> -Ds^2 d^2/ds^2)."""
    P, Pb = PHI[0], PHIB[0]
    return sp.expand(s * Lam**3 + (6 * s * Lam**2 - 2 * sigma - 2 * I * zeta) * P + 3 * s * P**2 * Pb
                     - chi * h**2 * PHI[2])
