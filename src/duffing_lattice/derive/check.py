"""Term-by-term comparison of the derived amplitude equations with the printed ones.

The printed terms are those of the paper (Eqs. "Seculares_1", "solu_u01", "Seculares_2",
"soliton" and Appendix table "auxiliares_sec_2"), as coded by hand in
``equations/amplitude.py``. Every comparison is made twice:

``uniform``
    K_n (hence Lambda_n) and zeta_n the same on every site, mu_n site-dependent (the paper's
    disorder);
``site-dependent``
    K_n, zeta_n and mu_n all varying from site to site (the paper's robustness study).

Symbolic comparisons use the site form of the derivation (bulk of the chain, or periodic
ends); random-point comparisons evaluate both sides at random complex amplitudes and random
Lambda, mu, zeta, Theta, sigma, sign and couplings. Rows ``G1 total`` / ``G2 total`` compare
the generated ``G1_derived`` / ``G2_derived`` with the hand-coded ``G1`` / ``G2`` on a whole
chain for each boundary condition.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import sympy as sp

from ..equations.coupling import mix_weight_terms
from . import engine as en
from . import paper
from .engine import I, Theta, chi_l, chi_nl, delta, s, sigma, site


class Row(NamedTuple):
    term: str
    verdict: str          # "matches" or "differs"
    max_rel_diff: float
    derived: str
    printed: str


CASES = ("uniform", "site-dependent")


# --- the printed equations in site symbols (rotating frame: B) --------------------------------
def _B(o=0):
    return site("B", o)


def _Bb(o=0):
    return site("Bb", o)


def _abs2(o=0):
    return _B(o) * _Bb(o)


def _to_site(e: sp.Expr, k: int = 0, side: int = 1) -> sp.Expr:
    """A bond-form expression of :mod:`.paper` in site symbols (bond (k, side) for k > 0)."""
    P = en.PLAIN
    rep = {P["Lam"]: site("Lam"), P["mu"]: site("mu"), P["zeta"]: site("zeta"), P["sign"]: s,
           P["B"]: _B(), P["Bb"]: _Bb()}
    if k:
        o = side * k
        rep.update({P["dB"]: _B() - _B(o), P["dBb"]: _Bb() - _Bb(o), P["dLam"]: site("Lam") - site("Lam", o),
                    paper.dC: _abs2() * _B() - _abs2(o) * _B(o),
                    paper.dM: site("mu") * _B() - site("mu", o) * _B(o)})
    return sp.expand(sp.sympify(e).xreplace(rep))


def _bond_sum(e: sp.Expr, chi, alpha: int) -> sp.Expr:
    return sp.Add(*[chi(k) * _to_site(e, k, sd) for k in range(1, alpha + 1) for sd in (1, -1)])


def _monomial_coefficients(e: sp.Expr) -> dict:
    P = en.PLAIN
    poly = sp.Poly(sp.expand(e), P["B"], P["Bb"])
    return {m: _to_site(c) for m, c in zip(poly.monoms(), poly.coeffs(), strict=True)}


def printed_G1_terms(alpha: int) -> dict:
    """Eq. "Seculares_1" as printed (``derive/paper.py``), term by term, in site symbols."""
    c = _monomial_coefficients(paper.G1.local)
    return {
        "G1: +-Lambda^3": c[(0, 0)],
        "G1: +-3|A|^2 A": c[(2, 1)] * _abs2() * _B(),
        "G1: (+-6 Lambda^2 + 2 i zeta + mu - 2 sigma) A": c[(1, 0)] * _B(),
        "G1: sum_k chi_l Delta_k{A}": _bond_sum(paper.G1.lin, chi_l, alpha),
    }


def printed_u1() -> dict:
    """Eq. "solu_u01" (non-rotating frame, A symbols), {(p, q): coefficient of e^{i(p + q Theta)T0}}."""
    L, mu, z = site("Lam"), site("mu"), site("zeta")
    A, Ab = site("A"), site("Ab")
    pos = {
        (2, -1): 3 * s * L * A**2 / ((Theta - 1) * (Theta - 3)),
        (1, 2): 3 * s * L**2 * A / (4 * Theta * (Theta + 1)),
        (1, -2): 3 * s * L**2 * A / (4 * Theta * (Theta - 1)),
        (2, 1): 3 * s * L * A**2 / ((Theta + 1) * (Theta + 3)),
        (3, 0): s * A**3 / 8,
        (0, 1): (2 * I * Theta * L * z / (Theta**2 - 1) + L * mu / (Theta**2 - 1)
                 + 3 * s * L**3 / (Theta**2 - 1) + 6 * s * L * A * Ab / (Theta**2 - 1)),
    }
    out = dict(pos)
    for (p, q), v in pos.items():
        out[(-p, -q)] = en.conj(v)
    return out


def _L_printed() -> dict:
    """L1..L5 and the quintic coefficient as printed (``derive/paper.py``), in site symbols."""
    c = _monomial_coefficients(paper.G2.local)
    return {name: c[m] for name, m in L_MONOMIAL.items()}


#: monomial (power of B_n, power of conj B_n) of each on-site coefficient in Eq. "Seculares_2"
L_MONOMIAL = {"L1": (2, 0), "L2": (0, 0), "L3": (1, 1), "L4": (1, 0), "L5": (2, 1), "quintic": (3, 2)}


def printed_couplings(alpha: int) -> dict:
    """F_chi_l, F_chi_l_chi_l and F_chi_nl as printed (``derive/paper.py``), in site symbols."""
    w = mix_weight_terms([chi_l(k) for k in range(1, alpha + 1)])
    return {"F_chi_l": _bond_sum(paper.G2.lin, chi_l, alpha),
            "F_chi_l_chi_l": sp.expand(sp.Add(*[wm * delta(_B(), m) for m, wm in enumerate(w)])),
            "F_chi_nl": _bond_sum(paper.G2.nl, chi_nl, alpha)}


PRINTED_TEXT = {
    "G1: +-Lambda^3": "+-Lambda_n^3",
    "G1: +-3|A|^2 A": "+-3 |A_n|^2 A_n",
    "G1: (+-6 Lambda^2 + 2 i zeta + mu - 2 sigma) A": "(+-6 Lambda_n^2 + 2 i zeta_n + mu(n) - 2 sigma) A_n",
    "G1: sum_k chi_l Delta_k{A}": "sum_k chi_l^(k) Delta_k{A}",
    "F_chi_l": ("sum_k chi_l^(k) [ +-( 3 A_n^2 Delta_k{conj A}/4 - 3 Delta_k{A|A|^2}/4 - 3 |A_n|^2 Delta_k{A}/2"
                " - 3 Lambda_n^2 Delta_k{A} ) - mu(n) Delta_k{A}/4 - Delta_k{mu A}/4 ]"),
    "F_chi_l_chi_l": ("sum_k sum_j chi_l^(k) chi_l^(j) [ Delta_|k-j|{A}/4 + Delta_{k+j}{A}/4 - Delta_j{A}/2"
                      " - Delta_k{A}/2 ]"),
    "F_chi_nl": "sum_k chi_nl^(k) [ 3 (A_n - A_{n+k})^2 conj(A_n - A_{n+k}) + 3 (A_n - A_{n-k})^2 conj(A_n - A_{n-k}) ]",
}


# --- the terms missing from the paper, in its notation (verified by check_terms) -------------
def missing_expressions(alpha: int) -> dict:
    """Derived minus printed, written with Delta_k, for each term that differs (site-dependent case).

    In the uniform case (and periodic ends or the bulk of the chain) every one of these is 0.
    """
    L, z, B = site("Lam"), site("zeta"), _B()
    u1 = sp.Add(*[chi_l(k) * delta(L, k) for k in range(1, alpha + 1)]) / (Theta**2 - 1)
    Fl, Fnl = [], []
    for k in range(1, alpha + 1):
        Fl.append(chi_l(k) * (
            s * (sp.Rational(3, 2) * (L**2 * delta(B, k) - delta(L**2 * B, k)) - delta(L**3, k) / 4
                 + 12 * L * B * delta(L, k) / (Theta**2 - 1) + 3 * L**2 * delta(L, k) / (Theta**2 - 1))
            + I / 2 * (z * delta(B, k) - delta(z * B, k))))
        for sd in (1, -1):
            DL, DB = L - site("Lam", sd * k), B - _B(sd * k)
            Fnl.append(chi_nl(k) * (6 * DL**2 * DB + DL**3))
    return {"u1 e^{i Theta T0}": u1, "F_chi_l": sp.Add(*Fl), "F_chi_nl": sp.Add(*Fnl)}


MISSING_TEXT = {
    "u1 e^{i Theta T0}": "+ sum_k chi_l^(k) Delta_k{Lambda} / (Theta^2 - 1)   (and c.c. at e^{-i Theta T0})",
    "F_chi_l": ("+ sum_k chi_l^(k) [ +-( 3 (Lambda_n^2 Delta_k{A} - Delta_k{Lambda^2 A})/2 - Delta_k{Lambda^3}/4"
                " + 12 Lambda_n A_n Delta_k{Lambda}/(Theta^2 - 1) + 3 Lambda_n^2 Delta_k{Lambda}/(Theta^2 - 1) )"
                " + i (zeta_n Delta_k{A} - Delta_k{zeta A})/2 ]"),
    "F_chi_nl": ("+ sum_k chi_nl^(k) sum_{+-} [ 6 (Lambda_n - Lambda_{n+-k})^2 (A_n - A_{n+-k})"
                 " + (Lambda_n - Lambda_{n+-k})^3 ]"),
}


def missing_terms(alpha: int = 2) -> dict:
    """{term: the terms the printed equation lacks, in the paper's notation}."""
    return dict(MISSING_TEXT)


# --- splitting the derived expressions ---------------------------------------------------------
def _chi_degrees(t: sp.Expr, alpha: int) -> tuple[int, int]:
    pw = t.as_powers_dict()
    dl = sum(int(pw.get(chi_l(k), 0)) for k in range(1, alpha + 1))
    dn = sum(int(pw.get(chi_nl(k), 0)) for k in range(1, alpha + 1))
    return dl, dn


def split_order2(G2: sp.Expr, alpha: int) -> dict:
    """Derived G2 (site form) split as in Eq. "Seculares_2": L1..L5 and the quintic (their
    coefficient, i.e. divided by the monomial), F_chi_l, F_chi_l_chi_l, F_chi_nl, and
    ``other`` for anything the printed equation has no place for."""
    out = {name: sp.Integer(0) for name in (*L_MONOMIAL, "F_chi_l", "F_chi_l_chi_l", "F_chi_nl", "other")}
    by_mono = {v: k for k, v in L_MONOMIAL.items()}
    B, Bb = _B(), _Bb()
    for t in sp.Add.make_args(sp.expand(G2)):
        if t == 0:
            continue
        dl, dn = _chi_degrees(t, alpha)
        if (dl, dn) == (1, 0):
            out["F_chi_l"] += t
        elif (dl, dn) == (2, 0):
            out["F_chi_l_chi_l"] += t
        elif (dl, dn) == (0, 1):
            out["F_chi_nl"] += t
        elif (dl, dn) == (0, 0):
            pw = t.as_powers_dict()
            mono = (int(pw.get(B, 0)), int(pw.get(Bb, 0)))
            nonlocal_ = any(en._INFO[x][1] != 0 for x in t.free_symbols if x in en._INFO)
            if mono in by_mono and not nonlocal_:
                out[by_mono[mono]] += t / (B**mono[0] * Bb**mono[1])
            else:
                out["other"] += t
        else:
            out["other"] += t
    return {k: sp.expand(v) for k, v in out.items()}


def split_order1(G1: sp.Expr, alpha: int) -> dict:
    names = list(printed_G1_terms(alpha))
    out = {n: sp.Integer(0) for n in names + ["G1: other"]}
    B, Bb = _B(), _Bb()
    for t in sp.Add.make_args(sp.expand(G1)):
        dl, dn = _chi_degrees(t, alpha)
        pw = t.as_powers_dict()
        mono = (int(pw.get(B, 0)), int(pw.get(Bb, 0)))
        if (dl, dn) == (1, 0):
            out[names[3]] += t
        elif (dl, dn) == (0, 0) and mono == (0, 0):
            out[names[0]] += t
        elif (dl, dn) == (0, 0) and mono == (2, 1):
            out[names[1]] += t
        elif (dl, dn) == (0, 0) and mono == (1, 0):
            out[names[2]] += t
        else:
            out["G1: other"] += t
    return out


def harmonic_name(key: tuple[int, int]) -> str:
    """``u1 e^{i(2-Theta) T0}`` for the harmonic p + q Theta."""
    p, q = key
    qs = {1: "Theta", -1: "-Theta"}.get(q, f"{q}Theta")
    if p == 0:
        freq = qs
    elif q == 0:
        freq = str(p)
    else:
        freq = f"{p}{'+' if q > 0 else ''}{qs}"
    return f"u1 e^{{i({freq}) T0}}" if (p and q) else f"u1 e^{{i {freq} T0}}"


def uniform_subs(expr: sp.Expr) -> sp.Expr:
    """K_n and zeta_n uniform: Lambda_{n+j} = Lambda_n, zeta_{n+j} = zeta_n (mu stays site-dependent)."""
    rep = {}
    for x in expr.free_symbols:
        if x in en._INFO:
            fam, o = en._INFO[x]
            if fam in ("Lam", "zeta") and o != 0:
                rep[x] = site(fam, 0)
    return expr.xreplace(rep)


# --- numerical comparison at random points -----------------------------------------------------
def _random_values(symbols, rng, npts: int) -> dict:
    vals = {}
    cplx = {}
    sgn = rng.choice([-1.0, 1.0], size=npts)
    for x in sorted(symbols, key=str):
        if x in en._INFO:
            fam, o = en._INFO[x]
            if fam in ("A", "B", "Ab", "Bb"):
                base = "A" if fam in ("A", "Ab") else "B"
                if (base, o) not in cplx:
                    cplx[(base, o)] = rng.normal(size=npts) + 1j * rng.normal(size=npts)
                v = cplx[(base, o)]
                vals[x] = v if fam == base else v.conj()
            elif fam == "Lam":
                vals[x] = rng.uniform(-1.2, -0.2, npts)
            elif fam == "mu":
                vals[x] = rng.uniform(-6.0, 1.0, npts)
            elif fam == "zeta":
                vals[x] = rng.uniform(0.05, 0.6, npts)
            else:
                raise ValueError(f"no random value for {x}")
        elif x == Theta:
            vals[x] = rng.uniform(0.25, 0.45, npts)
        elif x == sigma:
            vals[x] = rng.uniform(-20.0, 20.0, npts)
        elif x == s:
            vals[x] = sgn
        elif str(x).startswith("chi_"):
            vals[x] = rng.uniform(0.1, 2.5, npts)
        else:
            raise ValueError(f"no random value for {x}")
    return vals


def _evaluate(expr: sp.Expr, vals: dict, npts: int) -> np.ndarray:
    syms = sorted(expr.free_symbols, key=str)
    if not syms:
        return np.full(npts, complex(expr))
    f = sp.lambdify(syms, expr, modules="numpy")
    return np.broadcast_to(np.asarray(f(*[vals[x] for x in syms]), dtype=complex), (npts,))


def rel_diff(a: sp.Expr, b: sp.Expr, rng, npts: int = 40) -> float:
    """max over random points of |a - b| / max(|a|, |b|) (0 where both vanish)."""
    syms = a.free_symbols | b.free_symbols
    vals = _random_values(syms, rng, npts)
    va, vb = _evaluate(a, vals, npts), _evaluate(b, vals, npts)
    den = np.maximum(np.abs(va), np.abs(vb))
    num = np.abs(va - vb)
    r = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    return float(r.max())


def _string(expr: sp.Expr) -> str:
    return str(en.tidy(expr)) if expr != 0 else "0"


def _row(term, derived, printed, rng, derived_text=None, printed_text=None) -> Row:
    diff = sp.expand(derived - printed)
    zero = en.is_zero(diff)
    err = rel_diff(derived, printed, rng)
    if zero and err > 1e-9:
        raise en.DerivationError(f"{term}: symbolically equal but numerically {err}")
    return Row(term, "matches" if zero else "differs", err,
               derived_text if derived_text is not None else _string(derived),
               printed_text if printed_text is not None else _string(printed))


# --- the whole-chain comparison of the generated code with the hand-coded equations ------------
def chain_comparison(boundary: str, uniform: bool, seed: int = 0, N: int = 16, alpha: int = 2,
                     order: int = 2):
    """Max relative difference (over sites, normalized by max |hand-coded|) between the generated
    and the hand-coded G1 or G2 on a random chain, and the sites where it exceeds 1e-12."""
    from ..equations import amplitude as am
    from ..params import Chain
    from ..equations import derived as g

    rng = np.random.default_rng(seed)
    K = np.full(N, 1.1) if uniform else rng.uniform(0.6, 1.5, N)
    z = np.full(N, 0.3) if uniform else rng.uniform(0.1, 0.5, N)
    chain = Chain(zeta_eps=z, mu=rng.uniform(-6, 1, N), K=K, chi_l=tuple(rng.uniform(0.2, 2.5, alpha)),
                  chi_nl=tuple(rng.uniform(0.1, 1.0, alpha)), sign=int(rng.choice([-1, 1])), eps=0.01,
                  Theta=float(rng.uniform(0.3, 0.36)), boundary=boundary)
    A = rng.normal(size=(N, 3)) + 1j * rng.normal(size=(N, 3))
    cols = (chain.Lambda[:, None], chain.mu[:, None], chain.zeta_eps[:, None])
    args = (chain.Lambda, chain.mu, chain.zeta_eps, chain.chi_l, chain.chi_nl, chain.Theta, chain.sigma,
            chain.sign, boundary)
    if order == 1:
        h, d = am.G1(A, chain, *cols), g.G1_derived(A, *args)
    else:
        h, d = am.G2(A, chain, *cols), g.G2_derived(A, *args)
    r = np.abs(d - h).max(axis=1) / np.abs(h).max()
    return float(r.max()), [int(i) for i in np.nonzero(r > 1e-12)[0]]


# --- the table -------------------------------------------------------------------------------
def check_terms(order: int = 2, alpha: int = 2, seed: int = 0) -> list[Row]:
    """Compare every derived term with the printed one; see the module docstring.

    Returns rows (term, verdict "matches"/"differs", max relative difference at random points,
    derived expression, printed expression). Term names end in ``[uniform]`` or
    ``[site-dependent]`` (or ``[<case>, <boundary> ends]`` for the whole-chain rows).
    """
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    rng = np.random.default_rng(seed)
    d = en.derivation(alpha)
    rows: list[Row] = []
    pG1 = printed_G1_terms(alpha)
    pu1 = printed_u1()
    miss = missing_expressions(alpha)
    for case in CASES:
        sub = uniform_subs if case == "uniform" else (lambda e: e)
        tag = f" [{case}]"
        # -- Eq. "Seculares_1" / the eps part of Eq. "soliton"
        dG1 = split_order1(sub(d.G1), alpha)
        for name, pv in pG1.items():
            rows.append(_row(name + tag, dG1[name], sub(pv), rng, printed_text=PRINTED_TEXT[name]))
        if dG1["G1: other"] != 0:
            rows.append(_row("G1: other" + tag, dG1["G1: other"], sp.Integer(0), rng))
        # -- Eq. "solu_u01"
        keys = sorted(set(d.u1) | set(pu1), key=lambda k: (-(k[0] + k[1] / 3), k))
        for key in keys:
            p, q = key
            if p + q / 3 < 0:
                continue
            name = harmonic_name(key)
            dv = sub(d.u1.get(key, sp.Integer(0)))
            pv = sub(pu1.get(key, sp.Integer(0)))
            row = _row(name + tag, dv, pv, rng)
            if name in miss:
                if not en.is_zero(dv - pv - sub(miss[name])):
                    raise en.DerivationError(f"{name}: the missing-term formula is wrong")
            rows.append(row)
        if order == 1:
            continue
        # -- Eq. "Seculares_2" / the eps^2 part of Eq. "soliton"
        dG2 = split_order2(sub(d.G2_site), alpha)
        pL = _L_printed()
        for name in L_MONOMIAL:
            rows.append(_row(name + tag, dG2[name], sub(pL[name]), rng))
        pc = printed_couplings(alpha)
        for name, pv in pc.items():
            pv = sub(pv)
            row = _row(name + tag, dG2[name], pv, rng, printed_text=PRINTED_TEXT[name])
            if name in miss and not en.is_zero(dG2[name] - pv - sub(miss[name])):
                raise en.DerivationError(f"{name}: the missing-term formula is wrong")
            rows.append(row)
        rows.append(_row("other terms" + tag, dG2["other"], sp.Integer(0), rng))
    # -- whole chain: generated code vs hand-coded, per boundary
    for case in CASES:
        for boundary in ("periodic", "fixed", "free"):
            for o in ((1, 2) if order == 2 else (1,)):
                err, sites = chain_comparison(boundary, case == "uniform", seed=seed, alpha=alpha, order=o)
                verdict = "matches" if not sites else "differs"
                where = "all sites agree" if not sites else f"differs at sites {sites} of N = 16"
                rows.append(Row(f"G{o} total [{case}, {boundary} ends]", verdict, err,
                                f"G{o}_derived (derive/generated.py): {where}",
                                f"G{o} (equations/amplitude.py)"))
    return rows


def format_table(rows: list[Row]) -> str:
    """Plain-text table of :func:`check_terms` rows."""
    lines = [f"{'term':58s} {'verdict':8s} {'max rel diff':>12s}"]
    for r in rows:
        lines.append(f"{r.term:58s} {r.verdict:8s} {r.max_rel_diff:12.3e}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    import time

    t = time.perf_counter()
    rows = check_terms()
    print(format_table(rows))
    print(f"\n{time.perf_counter() - t:.1f} s")
    for r in rows:
        if r.verdict == "differs" and "total" not in r.term:
            print(f"\n{r.term}\n  derived: {r.derived}\n  printed: {r.printed}")
    print("\nmissing terms:")
    for k, v in missing_terms().items():
        print(f"  {k}: {v}")


def bond_form_text(alpha: int = 2) -> dict:
    """The derived G2 in the boundary-correct bond form, as text.

    ``G2 = local + sum_k chi_l^(k) sum_{+-} lin + sum_k chi_nl^(k) sum_{+-} nl`` with, for each
    bond, dX = X_n - X_{n+-k} (``neighbour_difference``) and P = G1 + 2 sigma A.
    """
    d = en.derivation(alpha)
    bf = en.bond_form(d.G2_bond, alpha)
    st = [en.PLAIN[x] for x in ("B", "Bb", "dB", "dBb", "dP", "dLam")]
    return {"local": str(en.tidy(bf.local, st)), "chi_l bond": str(en.tidy(bf.lin, st)),
            "chi_nl bond": str(en.tidy(bf.nl, st))}
