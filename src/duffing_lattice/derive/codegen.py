"""Code generation: every runnable form of the amplitude equations from their one authored form.

The authored forms are term tables (:class:`TermSet`): the derived order-2 terms are the
engine's output (:func:`.engine.derivation`, bond form), the paper's printed terms are written
once in :mod:`.paper`. From each table this module writes

* ``equations/derived.py`` and ``equations/printed.py`` -- the numpy right-hand sides;
* ``equations/compiled.py`` -- the numba kernels (lane-innermost) and their parameter packing;
* ``equations/jacobians.py`` -- the Wirtinger partial derivatives that
  ``solvers/newton.py`` assembles into the banded Jacobian dG/dA, dG/d(conj A);

and :mod:`.resonances` writes ``equations/resonances_generated.py`` with the same templates.
Each generated file starts with a line saying so. Regenerate with
``python -m duffing_lattice.derive.codegen`` (or ``duffing-lattice derive --write``); the test
``tests/test_derive.py::test_generated_modules_are_up_to_date`` fails on any difference.

A table is ``G = local + sum_k chi_l^(k) sum_(+-) lin + sum_k chi_nl^(k) sum_(+-) nl`` (+ the
printed ``F_chi_l chi_l`` weights), every part a polynomial in ``B`` (= A_n), ``Bb`` (= conj A_n)
and the bond differences ``dB``, ``dBb``, ``dLam`` and ``dX`` of on-site fields ``X``, with
coefficients in Lambda_n, mu_n, zeta_n, Theta, sigma and the sign.
"""

from __future__ import annotations

import functools
import re
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import sympy as sp

from . import engine as en
from sympy.printing.pycode import PythonCodePrinter

from ..atomic import write_text
from .engine import PLAIN, BondForm, Theta, first_line, sigma

I = sp.I  # noqa: E741 - the imaginary unit, as in engine.py
B, Bb, dB, dBb, dLam = (PLAIN[x] for x in ("B", "Bb", "dB", "dBb", "dLam"))
Lam, mu, zeta, sign = (PLAIN[x] for x in ("Lam", "mu", "zeta", "sign"))
PARAMS = (Lam, mu, zeta, Theta, sigma, sign)

EQUATIONS = Path(__file__).resolve().parent.parent / "equations"


class CodegenError(RuntimeError):
    """A term table does not have the structure the generated code assumes."""


@dataclass
class Field:
    """An on-site field X whose bond differences dX enter G2: X = local + sum_k chi_l^(k) sum lin."""

    name: str
    local: sp.Expr
    lin: sp.Expr = sp.Integer(0)

    @property
    def diff(self) -> sp.Symbol:
        return sp.Symbol("d" + self.name)


@dataclass
class TermSet:
    """One authored form: G1 and (optionally) G2 as bond forms, their fields and the mix flag."""

    name: str
    G1: BondForm
    G2: BondForm | None = None
    fields: tuple[Field, ...] = ()
    mix: bool = False
    doc: str = ""

    @property
    def diffs(self) -> list[sp.Symbol]:
        return [f.diff for f in self.fields]

    def state(self) -> list[sp.Symbol]:
        return [B, Bb, dB, dBb, dLam] + self.diffs

    def check(self) -> None:
        """Raise :class:`CodegenError` where a part leaves the structure the generators assume."""
        allowed_local = {B, Bb} | set(PARAMS)
        allowed_bond = allowed_local | {dB, dBb, dLam} | set(self.diffs)
        parts = [("G1.local", self.G1.local, allowed_local), ("G1.lin", self.G1.lin, {B, Bb, dB, dBb, dLam} | set(PARAMS)),
                 ("G1.nl", self.G1.nl, set())]
        if self.G2 is not None:
            parts += [("G2.local", self.G2.local, allowed_local), ("G2.lin", self.G2.lin, allowed_bond),
                      ("G2.nl", self.G2.nl, allowed_bond - set(self.diffs))]
        for f in self.fields:
            parts += [(f"{f.name}.local", f.local, allowed_local), (f"{f.name}.lin", f.lin, {dB})]
            if f.lin != 0 and sp.diff(f.lin, dB, 2) != 0:
                raise CodegenError(f"{self.name}: field {f.name} is not linear in dB")
        for what, expr, allowed in parts:
            extra = sp.sympify(expr).free_symbols - allowed
            if extra:
                raise CodegenError(f"{self.name}: {what} depends on {sorted(map(str, extra))}")


def _require_g2(ts: TermSet) -> BondForm:
    if ts.G2 is None:
        raise CodegenError(f"{ts.name}: the table has no order-2 terms")
    return ts.G2


def derived_terms(alpha: int = 2) -> TermSet:
    """The engine's derived order-2 terms (Eq. "Seculares_2", all secular terms) as a table."""
    d = en.derivation(alpha)
    pf = en.bond_form(en.reduce_sign(en._to_bond(d.P)), alpha)
    g1 = en.bond_form(d.G1_bond, alpha)
    g2 = en.bond_form(d.G2_bond, alpha)
    if pf.nl != 0 or g1.nl != 0:
        raise CodegenError("chi_nl enters at order 1")
    for name, ex in (("local", g2.local), ("nl", g2.nl)):
        if any(ex.has(PLAIN[x]) for x in ("P", "Pb", "dP", "dPb")):
            raise CodegenError(f"derived G2 {name} depends on the field P")
    if any(g2.lin.has(PLAIN[x]) for x in ("P", "Pb", "dPb")):
        raise CodegenError("derived G2 depends on P beyond the bond differences D{P}")
    fields = (Field("P", _plain_sign(pf.local), _plain_sign(pf.lin)),)
    from . import paper

    g1p = _plain_bond(g1)
    for part in ("local", "lin", "nl"):
        if sp.expand(getattr(g1p, part) - getattr(paper.G1, part)) != 0:
            raise CodegenError(f"the derived G1 ({part}) differs from Eq. 'Seculares_1' as printed")
    # G1 is one form: the printed one, which the derivation reproduces exactly (checked above)
    return TermSet("derived", paper.G1, _plain_bond(g2), fields, mix=False,
                   doc="the order-2 terms of the multiple-scales derivation (derive/engine.py)")


def printed_terms() -> TermSet:
    """The paper's printed terms (:mod:`.paper`) as a table."""
    from . import paper

    fields = tuple(Field(name, value) for name, (_, _, value) in paper.FIELDS.items())
    return TermSet("printed", paper.G1, paper.G2, fields, mix=paper.MIX,
                   doc='the printed terms of Appendix table "auxiliares_sec_2" (derive/paper.py)')


def _plain_sign(e: sp.Expr) -> sp.Expr:
    return sp.expand(en.reduce_sign(sp.sympify(e).xreplace({sign: en.s})).xreplace({en.s: sign}))


def _plain_bond(f: BondForm) -> BondForm:
    return BondForm(local=_plain_sign(f.local), lin=_plain_sign(f.lin), nl=_plain_sign(f.nl))


def collect(expr: sp.Expr, state: list[sp.Symbol]) -> list[tuple[sp.Expr, sp.Expr]]:
    """[(monomial in ``state``, coefficient)], coefficients factored, in a stable order."""
    return list(_collect(sp.sympify(expr), tuple(state)))


@functools.lru_cache(maxsize=None)
def _collect(expr: sp.Expr, state: tuple[sp.Symbol, ...]) -> tuple[tuple[sp.Expr, sp.Expr], ...]:
    expr = _plain_sign(expr)
    groups: dict[sp.Expr, sp.Expr] = defaultdict(lambda: sp.Integer(0))
    for t in sp.Add.make_args(expr):
        if t == 0:
            continue
        c, m = t.as_independent(*state, as_Add=False)
        groups[m] += c
    out = []
    for m in sorted(groups, key=lambda m: (sp.Poly(m, *state).total_degree(), str(m))):
        c = sp.factor(sp.cancel(sp.together(groups[m])))
        if c != 0:
            out.append((m, c))
    return tuple(out)


# --- numpy right-hand sides ------------------------------------------------------------------
_NUMPY_HEAD = '''{first}"""{title}

Generated from {source}: {doc}.
Rotating frame of Eq. "soliton": 2 i dA/dt + eps G1 + eps^2 G2 = 0.

Plain numpy; boundaries through the bond differences of ``equations/coupling.py``:
D^{{+-}}_k{{X}} = X_n - X_{{n+-k}} (fixed: X = 0 outside the chain, Lambda and the fields included;
free: a missing bond gives 0; periodic).

Arguments: A complex, shape (N,) or (N, B); Lam (Lambda_n), mu (mu(n)), zeta (zeta_eps, as
``Chain.zeta_eps``) per-site arrays of shape (N,) (or broadcastable to A, e.g. (N, 1)), or
scalars; chi_l, chi_nl sequences (k = 1..alpha); Theta, sigma floats; sign +1 / -1; boundary
"fixed" / "free" / "periodic".
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .coupling import {imports}
'''


_ARGS = ("A: Any, Lam: Any, mu: Any, zeta: Any, chi_l: Any, chi_nl: Any, Theta: float, sigma: float, "
         "sign: float, boundary: str")
_CALL = "A, Lam, mu, zeta, chi_l, chi_nl, Theta, sigma, sign, boundary"


def _code(expr: sp.Expr, state: list[sp.Symbol], indent: str, target: str) -> list[str]:
    lines = []
    for m, c in collect(expr, state):
        lines.append(f"{indent}# {m}")
        if m == 1:
            lines.append(f"{indent}{target} = {target} + ({en._py(c)})")
        else:
            lines.append(f"{indent}{target} = {target} + ({en._py(c)}) * {en._py(m)}")
    return lines


def _uses(exprs: list[sp.Expr]) -> set[str]:
    out: set[str] = set()
    for e in exprs:
        out |= {str(x) for x in sp.sympify(e).free_symbols}
    return out


def _bond_loop(chis: str, expr: sp.Expr, state: list[sp.Symbol], fields: tuple[Field, ...]) -> list[str]:
    """The per-bond loop of one part, computing only the differences it uses."""
    if expr == 0:
        return []
    used = _uses([expr])
    ind = "            "
    lines = [f"    for k, chi in enumerate({chis}, start=1):", "        if chi == 0.0:", "            continue",
             "        for side in (1, -1):"]
    if used & {"dB", "dBb"}:
        lines.append(f"{ind}dB = neighbour_difference(B, k, boundary, side)")
    if "dBb" in used:
        lines.append(f"{ind}dBb = dB.conj()")
    if "dLam" in used:
        lines.append(f"{ind}dLam = neighbour_difference(Lam, k, boundary, side)")
    for f in fields:
        if str(f.diff) in used:
            lines.append(f"{ind}{f.diff} = neighbour_difference({f.name}, k, boundary, side)")
    lines.append(f"{ind}acc = np.zeros_like(A)")
    lines += _code(expr, state, ind, "acc")
    lines.append(f"{ind}out = out + chi * acc")
    return lines


def _numpy_function(name: str, doc: str, part: BondForm, ts: TermSet, *, with_fields: bool,
                    chis: tuple[str, str] = ("chi_l", "chi_nl"), mix: bool = False, local: bool = True,
                    extra: str = "") -> str:
    state = ts.state()
    lines = [f"def {name}({_ARGS}) -> Any:", f'    """{doc}"""', "    A = np.asarray(A, dtype=complex)"]
    body_exprs = ([part.local] if local else []) + [part.lin, part.nl]
    used = _uses(body_exprs)
    lines.append("    Lam, mu, zeta = _site(Lam, A), _site(mu, A), _site(zeta, A)")
    lines.append("    B, Bb = A, A.conj()" if "Bb" in used else "    B = A")
    if with_fields:
        for f in ts.fields:
            if str(f.diff) not in used:
                continue
            if f.lin != 0:
                lines.append(f"    {f.name} = {f.name}_field({_CALL})")
            else:
                lines.append(f"    {f.name} = {en._py(f.local)}")
    lines.append("    out = np.zeros_like(A)")
    if local:
        lines += _code(part.local, state, "    ", "out")
    lines += _bond_loop(chis[0], part.lin, state, ts.fields)
    lines += _bond_loop(chis[1], part.nl, state, ts.fields)
    if mix:
        lines += ["    for m, w in enumerate(mix_weights(chi_l)):", "        if w != 0.0:",
                  "            out = out + w * delta(B, m, boundary)"]
    if extra:
        lines.append(extra)
    lines.append("    return out")
    return "\n".join(lines) + "\n"


def numpy_source(ts: TermSet, g1_name: str, g2_name: str, title: str, parts: bool = False, alpha: int = 2) -> str:
    """The numpy module of a table: its fields, G1 and G2 (and, with ``parts``, each part of G2)."""
    ts.check()
    imports = ["neighbour_difference"] + (["delta", "mix_weights"] if ts.mix else [])
    text = _NUMPY_HEAD.format(first=first_line("codegen"), title=title, source="derive/codegen.py", doc=ts.doc,
                              imports=", ".join(imports))
    text += f"\nALPHA_DERIVED = {alpha}  # coupling order of the symbolic chain the bond forms were checked on\n"
    text += en.SITE_HELPER
    for f in ts.fields:
        if f.lin == 0:
            continue
        text += "\n\n" + _numpy_function(f"{f.name}_field", f"The field {f.name} of the order-2 terms "
                                         f"(P = G1 + 2 sigma A: the O(eps) secular terms).",
                                         BondForm(f.local, f.lin, sp.Integer(0)), ts, with_fields=False)
    text += "\n\n" + _numpy_function(g1_name, 'The eps-order terms G1 of Eq. "soliton" (Eq. "Seculares_1").',
                                     ts.G1, ts, with_fields=False)
    g2 = _require_g2(ts)
    text += "\n\n" + _numpy_function(g2_name, 'The eps^2-order terms G2 of Eq. "soliton".', g2, ts,
                                     with_fields=True, mix=ts.mix)
    if parts:
        z = sp.Integer(0)
        text += "\n\n" + _numpy_function(g2_name + "_local", "The on-site part of G2.",
                                         BondForm(g2.local, z, z), ts, with_fields=False)
        text += "\n\n" + _numpy_function(g2_name + "_chi_l", "The chi_l part of G2 (one sum over k).",
                                         BondForm(z, g2.lin, z), ts, with_fields=True, local=False)
        text += "\n\n" + _numpy_function(g2_name + "_chi_nl", "The chi_nl part of G2.",
                                         BondForm(z, z, g2.nl), ts, with_fields=False, local=False)
    return text


def coefficient_source(exprs: dict[str, sp.Expr], args: dict[str, tuple[str, ...]]) -> str:
    """numpy functions ``name(args) -> value`` of coefficient expressions (e.g. L1..L5)."""
    out = ""
    for name, e in exprs.items():
        sig = ", ".join(f"{a}: Any" for a in args[name])
        out += f"\n\ndef {name}({sig}) -> Any:\n    \"\"\"{name} = {sp.sstr(e)}.\"\"\"\n    return {en._py(e)}\n"
    return out


# --- Wirtinger partial derivatives -----------------------------------------------------------
_JAC_HEAD = '''{first}"""Wirtinger partial derivatives of the amplitude equations' term tables.

Generated from the tables of ``derive/codegen.py`` (the derived terms of ``derive/engine.py`` and
the printed ones of ``derive/paper.py``). For each table ``T`` and part ``X`` (G1, G2: local,
per-bond chi_l and chi_nl), ``T_X(v)`` returns the partial derivatives of the part with respect
to B (= A_n), Bb (= conj A_n), the bond differences dB, dBb and the field differences dP, dC, dM,
keyed by name (missing keys are zero). ``v`` maps "B", "Bb", "dB", "dBb", "dLam", the field
differences, "Lam", "mu", "zeta" (per-site arrays) and "Theta", "sigma", "sign" (floats).
``FIELDS[T]`` lists each field with the partials of its on-site value and the coefficient of dB
in its per-bond part (``solvers/newton.py`` assembles the banded Jacobian from these).
"""

from __future__ import annotations

from typing import Any, Mapping
'''


def _partials(expr: sp.Expr, wrt: list[sp.Symbol], state: list[sp.Symbol]) -> dict[str, sp.Expr]:
    """Partials term by term: each collected coefficient (already factored) times d(monomial)."""
    out = {}
    terms = collect(expr, state)
    for x in wrt:
        dx = sp.Add(*[c * sp.diff(m, x) for m, c in terms if m.has(x)])
        if dx != 0:
            out[str(x)] = dx
    return out


def _mapping_function(name: str, doc: str, values: dict[str, sp.Expr]) -> str:
    used = sorted(_uses(list(values.values())))
    lines = [f"def {name}(v: Mapping[str, Any]) -> dict[str, Any]:", f'    """{doc}"""']
    for u in used:
        lines.append(f"    {u} = v[{u!r}]")
    items = ", ".join(f"{k!r}: {en._py(e)}" for k, e in values.items())
    lines.append(f"    return {{{items}}}")
    return "\n".join(lines) + "\n"


def jacobian_source(tables: list[TermSet]) -> str:
    text = _JAC_HEAD.format(first=first_line("codegen"))
    fields_py = {}
    for ts in tables:
        ts.check()
        wrt = [B, Bb, dB, dBb] + ts.diffs
        parts = [("G1_local", ts.G1.local), ("G1_lin", ts.G1.lin)]
        if ts.G2 is not None:
            parts += [("G2_local", ts.G2.local), ("G2_lin", ts.G2.lin), ("G2_nl", ts.G2.nl)]
        for pname, expr in parts:
            text += "\n\n" + _mapping_function(f"{ts.name}_{pname}", f"Partials of {pname} ({ts.name} terms).",
                                               _partials(expr, wrt, ts.state()))
        entries = []
        for f in ts.fields:
            fname = f"{ts.name}_field_{f.name}"
            vals = {"value": f.local, **_partials(f.local, [B, Bb], ts.state())}
            text += "\n\n" + _mapping_function(fname, f"The field {f.name}: on-site value and its partials.", vals)
            link = sp.diff(f.lin, dB)
            if link.free_symbols:
                raise CodegenError(f"{ts.name}: field {f.name}'s coupling coefficient depends on the state")
            entries.append(f"({f.name!r}, {fname}, {float(link)!r})")
        fields_py[ts.name] = "(" + ", ".join(entries) + ("," if len(entries) == 1 else "") + ")"
    text += "\n\n#: table -> ((field name, value/partials function, coefficient of dB in its chi_l part), ...)\n"
    text += "FIELDS: dict[str, Any] = {\n" + "".join(f"    {k!r}: {v},\n" for k, v in fields_py.items()) + "}\n"
    text += "#: tables with the printed F_chi_l chi_l (a linear sum of Delta_m, weights mix_weights(chi_l))\n"
    text += "MIX: dict[str, bool] = {" + ", ".join(f"{ts.name!r}: {ts.mix}" for ts in tables) + "}\n"
    return text


# --- numba kernels ---------------------------------------------------------------------------
_KERNEL_HEAD = '''{first}"""Compiled (numba) right-hand sides of the amplitude equations, one per term table.

Generated from the tables of ``derive/codegen.py``. Each ``<kernel>_rhs(t, y, P, shared, scratch,
out)`` has the calling convention of ``equations/kernels.py`` (it is the lane loop's right-hand
side as it stands). Lane group of W trajectories, the lane innermost: ``y`` (2N, W)
[Re A; Im A]; ``P`` (rows, N, W) packed by ``pack_<kernel>`` (row 0 is Lambda_n, the others the
real and imaginary parts of the coefficients that depend on the site), then eps and Theta;
``scratch`` = (``S`` (``SCRATCH_ROWS``, N, W): the fields and the bond sums, ``work`` (``WORK_ROWS``,
W)); ``out`` (2N, W)
written with dA/dt = i (eps G1 + eps^2 G2) / 2 (``eps`` (W,) per lane). Every lane is computed
with the same arithmetic whatever W is (no cross-lane operations), so a lane's result does not
depend on its batch. ``<kernel>_rhs_one_lane`` is the same kernel for a group of one lane (a single
trajectory), statement by statement with lane loops of one trip: the same numbers, bitwise, about
1.8x faster there.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..jit import njit
from .coupling import bond_sum, mix_weights, neighbour_difference
from .lanes import neighbour
'''


@dataclass
class _Rows:
    """Coefficient rows of one kernel (row 0: Lambda)."""

    names: list[str] = field(default_factory=lambda: ["Lam"])
    exprs: list[sp.Expr] = field(default_factory=lambda: [Lam])
    parts: list[str] = field(default_factory=lambda: ["re"])

    def add(self, c: sp.Expr, part: str) -> int:
        for i, (e, p) in enumerate(zip(self.exprs, self.parts, strict=True)):
            if p == part and sp.expand(e - c) == 0:
                return i
        self.exprs.append(c)
        self.parts.append(part)
        self.names.append(f"{part}({sp.sstr(c)[:40]})")
        return len(self.exprs) - 1


_R = {n: sp.Symbol(n, real=True) for n in ("br", "bi", "a2", "dbr", "dbi", "d2", "dl")}


def _value(m: sp.Expr, ts: TermSet) -> sp.Expr:
    """A monomial in real symbols: B = br + i bi, |B|^2 = a2, dB = dbr + i dbi, |dB|^2 = d2, ..."""
    pw = m.as_powers_dict()
    a, b = int(pw.get(B, 0)), int(pw.get(Bb, 0))
    c, d = int(pw.get(dB, 0)), int(pw.get(dBb, 0))
    zB, zd = _R["br"] + I * _R["bi"], _R["dbr"] + I * _R["dbi"]
    v = _R["a2"]**min(a, b) * (zB if a >= b else sp.conjugate(zB))**abs(a - b)
    v = v * _R["d2"]**min(c, d) * (zd if c >= d else sp.conjugate(zd))**abs(c - d)
    v = v * _R["dl"]**int(pw.get(dLam, 0))
    for f in ts.fields:
        e = int(pw.get(f.diff, 0))
        if e:
            v = v * (sp.Symbol(f"d{f.name}r", real=True) + I * sp.Symbol(f"d{f.name}i", real=True))**e
    return v


def _coefficient(c: sp.Expr, rows: _Rows, row_var: str) -> sp.Expr:
    """The coefficient as kernel code: a literal (numbers and the sign) or packed rows."""
    re, im = (sp.expand(x) for x in sp.expand(c).as_real_imag())
    out = sp.Integer(0)
    for part, val in (("re", re), ("im", im)):
        if val == 0:
            continue
        if val.free_symbols <= {sign}:
            lit = val
        else:
            i = rows.add(sp.factor(sp.cancel(sp.together(val))), part)
            lit = sp.Symbol(f"{row_var}[{i}, n, b]", real=True)
        out += lit if part == "re" else I * lit
    return out


_BOND_VARS = ("dbr", "dbi", "d2", "dl", "dPr", "dPi", "dCr", "dCi", "dMr", "dMi")


def _sided(e: sp.Expr, suffix: str) -> sp.Expr:
    rep = {sp.Symbol(n, real=True): sp.Symbol(n + suffix, real=True) for n in _BOND_VARS}
    return e.xreplace(rep)


def _side_sum(v: sp.Expr) -> sp.Expr:
    """v(bond +) + v(bond -), each on-site factor written once: sum_t site_t (bond_t(+) + bond_t(-))."""
    bond_syms = {sp.Symbol(n + sfx, real=True) for n in _BOND_VARS for sfx in "pm"}
    groups: dict[sp.Expr, sp.Expr] = defaultdict(lambda: sp.Integer(0))
    for t in sp.Add.make_args(sp.expand(_sided(v, "p") + _sided(v, "m"))):
        site_part, bond_part = sp.Integer(1), sp.Integer(1)
        for f in sp.Mul.make_args(t):
            if f.free_symbols & bond_syms:
                bond_part *= f
            else:
                site_part *= f
        groups[site_part] += bond_part
    by_bond: dict[sp.Expr, sp.Expr] = defaultdict(lambda: sp.Integer(0))
    for site_part, bond_sum in groups.items():
        by_bond[bond_sum] += site_part
    out = []
    for bond_sum, site_sum in by_bond.items():
        if site_sum == 1:
            out.append(sp.UnevaluatedExpr(bond_sum) if bond_sum.is_Add else bond_sum)
        elif bond_sum.is_Add:
            out.append(sp.Mul(site_sum, sp.UnevaluatedExpr(bond_sum), evaluate=False))
        else:
            out.append(site_sum * bond_sum)
    return sp.Add(*out)


def _real_imag(expr: sp.Expr, ts: TermSet, rows: _Rows) -> tuple[sp.Expr, sp.Expr]:
    """A part's real and imaginary parts in the kernels' symbols (packed rows, br, bi, a2, bond
    differences), expanded."""
    re_acc, im_acc = sp.Integer(0), sp.Integer(0)
    for m, c in collect(expr, ts.state()):
        r, i = sp.expand(_coefficient(c, rows, "P") * _value(m, ts)).as_real_imag()
        re_acc += r
        im_acc += i
    return sp.expand(re_acc), sp.expand(im_acc)


def _accumulate(expr: sp.Expr, ts: TermSet, rows: _Rows, tr: str, ti: str, scale: str, indent: str,
                sides: bool = False) -> list[str]:
    """Lines ``tr += scale (Re part)``, ``ti += ...`` of a part; with ``sides``, summed over both bonds."""
    lines = []
    for tgt, v in zip((tr, ti), _real_imag(expr, ts, rows), strict=True):
        if v == 0:
            continue
        code = _kpy(_side_sum(v)) if sides else _kpy(v)
        lines.append(f"{indent}{tgt} += {scale}({code})" if scale else f"{indent}{tgt} += {code}")
    return lines


class _KernelPrinter(PythonCodePrinter):  # type: ignore[misc]
    """Python code for numba: small integer powers as products, rationals as floats."""

    def _print_ImaginaryUnit(self, e: sp.Expr) -> str:
        return "1j"

    def _print_Rational(self, e: sp.Rational) -> str:
        return repr(float(e)) if e.q != 1 else f"{e.p}.0"

    def _print_Integer(self, e: sp.Integer) -> str:
        return f"{e.p}.0"

    def _print_Pow(self, e: sp.Expr, rational: bool = False) -> str:
        base, ex = e.as_base_exp()
        if ex.is_Integer and 1 < ex <= 4:
            b = self.parenthesize(base, sp.printing.precedence.PRECEDENCE["Mul"])
            return "(" + " * ".join([b] * int(ex)) + ")"
        return str(super()._print_Pow(e, rational=rational))


def _kpy(e: sp.Expr) -> str:
    return str(_KernelPrinter({"standard": "python3"}).doprint(e))


def _needs(lines: list[str]) -> set[str]:
    return set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", "\n".join(lines)))


def _reads(needs: set[str], ts: TermSet, indent: str, bond: bool) -> list[str]:
    """Read (and difference) what the lines use; with ``bond``, for both sides (suffix p, m)."""
    out = []
    sided = {n + sfx for n in ("dbr", "dbi", "d2") for sfx in "pm"}
    if needs & ({"br", "bi", "a2"} | sided):
        out += [f"{indent}br = y[n, b]", f"{indent}bi = y[N + n, b]"]
    if "a2" in needs:
        out.append(f"{indent}a2 = br * br + bi * bi")
    if not bond:
        return out
    for sfx, jj, ws, wn in (("p", "jp", "wsp", "wnp"), ("m", "jm", "wsm", "wnm")):
        if needs & {f"dbr{sfx}", f"dbi{sfx}", f"d2{sfx}"}:
            out += [f"{indent}dbr{sfx} = {ws} * br - {wn} * y[{jj}, b]",
                    f"{indent}dbi{sfx} = {ws} * bi - {wn} * y[N + {jj}, b]"]
        if f"d2{sfx}" in needs:
            out.append(f"{indent}d2{sfx} = dbr{sfx} * dbr{sfx} + dbi{sfx} * dbi{sfx}")
        if f"dl{sfx}" in needs:
            out.append(f"{indent}dl{sfx} = {ws} * P[0, n, b] - {wn} * P[0, {jj}, b]")
        for i, f in enumerate(ts.fields):
            if f"d{f.name}r{sfx}" in needs or f"d{f.name}i{sfx}" in needs:
                out += [f"{indent}d{f.name}r{sfx} = {ws} * S[{2 * i}, n, b] - {wn} * S[{2 * i}, {jj}, b]",
                        f"{indent}d{f.name}i{sfx} = {ws} * S[{2 * i + 1}, n, b] - {wn} * S[{2 * i + 1}, {jj}, b]"]
    return out


#: Bond differences of the state: their weighted sums over the bonds (sum_k chi_l^(k) (X(-k) +
#: X(+k))) are formed in pass 1, before any field.
_STATE_BONDS = ("dbr", "dbi")
#: The bond sum of Lambda (``dl``) does not change in time: a packed row, computed once by
#: ``pack_<kernel>`` with :func:`~duffing_lattice.equations.coupling.bond_sum` (the kernels' own
#: arithmetic) instead of at every evaluation (20 % of the derived order-2 kernel).
LAMBDA_BOND_SUM = sp.Function("bond_sum", real=True)(Lam)


def _row_code(e: sp.Expr, sites_last: bool) -> str:
    """A packed row as numpy code; the bond sum of Lambda over axis 0 (the twin) or the last axis
    (the packing of a batch, (B, N))."""
    if e == LAMBDA_BOND_SUM:
        if sites_last:
            return "np.moveaxis(bond_sum(np.moveaxis(Lam, -1, 0), chi_l, boundary), 0, -1)"
        return "bond_sum(Lam, chi_l, boundary)"
    return _kpy(e)


def _lin_split(expr: sp.Expr, ts: TermSet, rows: _Rows) -> tuple[dict[str, sp.Expr], dict[str, sp.Expr]]:
    """A linear-coupling part as sum_X c_X X over the one-sided bond differences X (``dbr``,
    ``dbi``, ``dl``, ``dPr``, ...), real and imaginary parts: ({X: c_X}, {X: c_X}), each c_X a
    function of the site alone. Summed over the bonds, sum_k chi_l^(k) sum_(+-) c_X X(+-k) =
    c_X L_X with L_X = sum_k chi_l^(k) (X(-k) + X(+k)): the kernels form each L_X once per site and
    multiply it by its coefficient once, instead of once per bond (the derived order-2 kernel at 32
    lanes: 22.35 against 15.23 us a call)."""
    bonds = {sp.Symbol(n, real=True): n for n in _BOND_VARS}
    out: list[dict[str, sp.Expr]] = []
    for v in _real_imag(expr, ts, rows):
        coeffs: dict[str, sp.Expr] = defaultdict(lambda: sp.Integer(0))
        for t in sp.Add.make_args(v):
            if t == 0:
                continue
            found = [s for s in t.free_symbols if s in bonds]
            if len(found) != 1 or sp.degree(t, found[0]) != 1:
                raise CodegenError(f"{ts.name}: the linear coupling term {t} is not linear in one bond difference")
            coeffs[bonds[found[0]]] += sp.cancel(t / found[0])
        out.append({x: coeffs[x] for x in _BOND_VARS if x in coeffs and coeffs[x] != 0})
    return out[0], out[1]


def _site_code(expr: sp.Expr, ts: TermSet, rows: _Rows) -> tuple[str, str]:
    """Real and imaginary parts of an on-site part as kernel code ("0.0" where a part vanishes)."""
    re, im = _real_imag(expr, ts, rows)
    return (_kpy(re) if re != 0 else "0.0"), (_kpy(im) if im != 0 else "0.0")


def _combine(coeffs: dict[str, sp.Expr], home: dict[str, str]) -> str | None:
    """sum_X c_X L_X as kernel code, the sums L_X read from their ``home``; None if empty."""
    if not coeffs:
        return None
    return _kpy(sp.Add(*(c * sp.Symbol(home[x], real=True) for x, c in coeffs.items())))


@dataclass
class _Plan:
    """The statements of one kernel, shared by the compiled kernel and its numpy twin."""

    two: bool
    mix: bool
    n_fields: int
    state_bonds: list[str]
    home: dict[str, str]
    work: list[str]
    n_scratch: int
    sums: list[str]              # pass 1: the state's bond sums, cl * (Xm + Xp)
    mix_sums: list[str]          # pass 1: wm * (dbrm + dbrp)
    field_lines: list[str]       # pass 1: the fields
    field_sums: list[str]        # last pass: cl * (dXm + dXp) of the fields
    nl_sums: list[str]           # last pass: cnl * (...)
    final: list[str]             # last pass: G1, G2 (scalars g1r, g1i, g2r, g2i)


def _plan(ts: TermSet, order: int, rows: _Rows) -> _Plan:
    ts.check()
    two = order == 2 and ts.G2 is not None
    g2 = _require_g2(ts) if two else None
    fields = ts.fields if two else ()
    mix = bool(two and ts.mix)
    g1_site = _site_code(ts.G1.local, ts, rows)
    g2_site = _site_code(g2.local, ts, rows) if g2 is not None else ("0.0", "0.0")
    f_site = [_site_code(f.local, ts, rows) for f in fields]
    g1_lin = _lin_split(ts.G1.lin, ts, rows)
    g2_lin = _lin_split(g2.lin, ts, rows) if g2 is not None else ({}, {})
    f_lin = [_lin_split(f.lin, ts, rows) if f.lin != 0 else ({}, {}) for f in fields]
    used: set[str] = set()
    for split in (g1_lin, g2_lin, *f_lin):
        used |= set(split[0]) | set(split[1])
    state_bonds = [x for x in _STATE_BONDS if x in used]
    field_bonds = [x for x in _BOND_VARS if x in used and x not in _STATE_BONDS and x != "dl"]
    if any(x in field_bonds for p in f_lin for x in (*p[0], *p[1])):
        raise CodegenError(f"{ts.name}: a field's coupling depends on a field")
    home: dict[str, str] = {}
    if "dl" in used:
        home["dl"] = f"P[{rows.add(LAMBDA_BOND_SUM, 're')}, n, b]"
    r = 2 * len(fields)
    for x in state_bonds + (["wr", "wi"] if mix else []):
        home[x] = f"S[{r}, n, b]"
        r += 1
    nl_acc = _accumulate(g2.nl, ts, rows, "NLR", "NLI", "cnl * ", "", sides=True) if g2 is not None else []
    work = field_bonds + (["nlr", "nli"] if nl_acc else [])
    for k, x in enumerate(work):
        home[x] = f"w{k}[b]"
    sums = [f"{home[x]} += cl * ({x}m + {x}p)" for x in state_bonds]
    mix_sums = [f"{home['wr']} += wm * (dbrm + dbrp)", f"{home['wi']} += wm * (dbim + dbip)"] if mix else []
    field_lines = []
    for i, (site, lin) in enumerate(zip(f_site, f_lin, strict=True)):
        for part, tgt in ((0, f"S[{2 * i}, n, b]"), (1, f"S[{2 * i + 1}, n, b]")):
            field_lines.append(f"{tgt} = {site[part]}")
            code = _combine(lin[part], home)
            if code is not None:
                field_lines.append(f"{tgt} += {code}")
    field_sums = [f"{home[x]} += cl * ({x}m + {x}p)" for x in field_bonds]
    nl_sums = [ln.replace("NLR", home["nlr"]).replace("NLI", home["nli"]) for ln in nl_acc]
    final = []
    for g, site, lin, extra in (("g1", g1_site, g1_lin, ("", "")),
                                ("g2", g2_site, g2_lin, ("wr", "wi"))) if two else (("g1", g1_site, g1_lin, ("", "")),):
        for part, sfx in ((0, "r"), (1, "i")):
            final.append(f"{g}{sfx} = {site[part]}")
            code = _combine(lin[part], home)
            if code is not None:
                final.append(f"{g}{sfx} += {code}")
            if g == "g2" and mix:
                final.append(f"{g}{sfx} += {home[extra[part]]}")
            if g == "g2" and nl_acc:
                final.append(f"{g}{sfx} += {home['nl' + sfx]}")
    return _Plan(two, mix, len(fields), state_bonds, home, work, r, sums, mix_sums, field_lines,
                 field_sums, nl_sums, final)


def kernel_source_one(kname: str, ts: TermSet, order: int) -> tuple[str, _Rows, _Plan]:
    """One kernel ``{kname}_rhs`` (and its one-lane twin), with the plan its numpy twin follows.

    Pass 1, site by site: the bond sums L_X of the state (and of the mix weights; Lambda's is a
    packed row), then the on-site fields. Last pass (fused into pass 1 when there are no fields): the bond sums
    of the fields and the nonlinear coupling, then G1 (and G2) and dA/dt. Every loop over the
    lanes writes few arrays, so that it vectorizes.
    """
    rows = _Rows()
    pl = _plan(ts, order, rows)
    i8, i12, i16 = " " * 8, " " * 12, " " * 16
    nb = [f"{i12}jp, wsp, wnp = neighbour(n, m, N, bc, 1)", f"{i12}jm, wsm, wnm = neighbour(n, m, N, bc, -1)"]
    state_homes = pl.state_bonds + (["wr", "wi"] if pl.mix else [])
    pass1: list[str] = []
    if state_homes:
        pass1 += [f"{i8}for b in range(W):"] + [f"{i12}{pl.home[x]} = 0.0" for x in state_homes]
    if pl.sums:
        pass1 += [f"{i8}for m in range(1, alpha + 1):", f"{i12}cl = chi_l[m - 1]", f"{i12}if cl == 0.0:",
                  f"{i16}continue"] + nb + [f"{i12}for b in range(W):"]
        pass1 += _reads(_needs(pl.sums), ts, i16, True) + [i16 + s for s in pl.sums]
    if pl.mix:
        # F_chi_l chi_l reaches 2 alpha
        pass1 += [f"{i8}for m in range(1, 2 * alpha + 1):", f"{i12}wm = wmix[m]", f"{i12}if wm == 0.0:",
                  f"{i16}continue"] + nb + [f"{i12}for b in range(W):"]
        pass1 += _reads(_needs(pl.mix_sums), ts, i16, True) + [i16 + s for s in pl.mix_sums]
    if pl.field_lines:
        pass1 += [f"{i8}for b in range(W):"] + _reads(_needs(pl.field_lines), ts, i12, False)
        pass1 += [i12 + s for s in pl.field_lines]
    last: list[str] = []
    if pl.work:
        last += [f"{i8}for b in range(W):"] + [f"{i12}{pl.home[x]} = 0.0" for x in pl.work]
    if pl.field_sums or pl.nl_sums:
        conds = (["cl == 0.0"] if pl.field_sums else []) + (["cnl == 0.0"] if pl.nl_sums else [])
        last += [f"{i8}for m in range(1, alpha + 1):"]
        last += [f"{i12}cl = chi_l[m - 1]"] if pl.field_sums else []
        last += [f"{i12}cnl = chi_nl[m - 1]"] if pl.nl_sums else []
        last += [f"{i12}if {' and '.join(conds)}:", f"{i16}continue"] + nb
        for cond, lines in (("cl != 0.0", pl.field_sums), ("cnl != 0.0", pl.nl_sums)):
            if lines:
                last += [f"{i12}if {cond}:", f"{i16}for b in range(W):"]
                last += _reads(_needs(lines), ts, i16 + "    ", True) + [i16 + "    " + s for s in lines]
    last += [f"{i8}for b in range(W):"] + _reads(_needs(pl.final), ts, i12, False) + [i12 + s for s in pl.final]
    if pl.two:
        last += [f"{i12}e1 = eps[b]", f"{i12}e2 = e1 * e1",
                 f"{i12}out[n, b] = -0.5 * (e1 * g1i + e2 * g2i)",
                 f"{i12}out[N + n, b] = 0.5 * (e1 * g1r + e2 * g2r)"]
    else:
        last += [f"{i12}out[n, b] = -0.5 * (eps[b] * g1i)", f"{i12}out[N + n, b] = 0.5 * (eps[b] * g1r)"]
    views = [f"    w{k} = work[{k}]" for k in range(len(pl.work))]
    if pl.n_fields:
        body = ["    for n in range(N):"] + pass1 + views + ["    for n in range(N):"] + last
    else:
        body = views + ["    for n in range(N):"] + pass1 + last

    def head(name: str, doc: str, lines: list[str], shape: str) -> list[str]:
        return ["", "",
                "@njit(refcount=False)",
                f"def {name}(t: Any, y: Any, P: Any, shared: Any, scratch: Any, out: Any) -> None:",
                f'    """{doc}"""',
                f"    _model, chi_l, {_used('chi_nl', lines)}, {_used('wmix', lines)}, {_used('sign', lines)}, "
                f"{_used('bc', lines)} = shared",
                f"    {_used('S', lines)}, {_used('work', lines)} = scratch",
                "    eps = P[P.shape[0] - 2, 0]",
                shape,
                "    N = n2 // 2",
                "    alpha = chi_l.size"]

    # One lane: the same statements with lane loops of one trip, which the compiler removes (a loop
    # of W trips carries its vectorization checks and remainder for a single lane)
    one = [line.replace("for b in range(W):", "for b in range(1):") for line in body]
    lanes = head(f"{kname}_rhs", f"dA/dt of the {ts.name} terms at order {order} for a lane group (see the "
                 "module docstring).", body, "    n2, W = y.shape")
    single = head(f"{kname}_rhs_one_lane", f"``{kname}_rhs`` for one lane (W = 1), statement by statement.",
                  one, "    n2 = y.shape[0]")
    return "\n".join(lanes + body) + "\n" + "\n".join(single + one) + "\n", rows, pl


def _used(name: str, body: list[str]) -> str:
    """``name``, or ``_name`` where the kernel body never reads it (an unpacked, unused field)."""
    return name if re.search(rf"\b{name}\b", "\n".join(body)) else f"_{name}"


def _np_lines(lines: list[str], indent: str) -> list[str]:
    """Per-lane kernel statements as whole-array numpy statements (same operations, same order)."""
    out = []
    for ln in lines:
        ln = re.sub(r"P\[(\d+), n, b\]", r"p[\1]", ln)
        ln = re.sub(r"S\[(\d+), n, b\]", r"s\1", ln)
        ln = ln.replace("[b]", "")
        out.append(indent + ln.lstrip())
    return out


def _np_reads(needs: set[str], ts: TermSet, indent: str) -> list[str]:
    out = []
    for sfx, side in (("p", 1), ("m", -1)):
        if needs & {f"dbr{sfx}", f"dbi{sfx}", f"d2{sfx}"}:
            out += [f"{indent}dbr{sfx} = neighbour_difference(br, m, boundary, {side})",
                    f"{indent}dbi{sfx} = neighbour_difference(bi, m, boundary, {side})"]
        if f"d2{sfx}" in needs:
            out.append(f"{indent}d2{sfx} = dbr{sfx} * dbr{sfx} + dbi{sfx} * dbi{sfx}")
        if f"dl{sfx}" in needs:
            out.append(f"{indent}dl{sfx} = neighbour_difference(Lam, m, boundary, {side})")
        for i, f in enumerate(ts.fields):
            if f"d{f.name}r{sfx}" in needs or f"d{f.name}i{sfx}" in needs:
                out += [f"{indent}d{f.name}r{sfx} = neighbour_difference(s{2 * i}, m, boundary, {side})",
                        f"{indent}d{f.name}i{sfx} = neighbour_difference(s{2 * i + 1}, m, boundary, {side})"]
    return out


def numpy_twin_source(kname: str, ts: TermSet, order: int, rows: _Rows, pl: _Plan) -> str:
    """``{kname}_G``: G1 (and G2) in numpy with the kernel's arithmetic, operation for operation
    (the statements of its plan, site arrays for lane scalars), so that the scipy path and the
    compiled path evaluate the same floating-point numbers."""
    i4, i8 = "    ", " " * 8
    body = [f"def {kname}_G({_ARGS}) -> tuple[Any, Any]:",
            f'    """(G1, G2) of the {ts.name} terms at order {order} (G2 = 0 at order 1), with the arithmetic of '
            f'``{kname}_rhs``."""',
            "    A = np.asarray(A, dtype=complex)",
            "    Lam, mu, zeta = _site(Lam, A), _site(mu, A), _site(zeta, A)",
            "    alpha = len(chi_l)",
            "    p = [" + ", ".join(_row_code(e, False) for e in rows.exprs) + "]",
            "    br, bi = A.real, A.imag",
            "    a2 = br * br + bi * bi"]
    if pl.mix:
        body.append("    wmix = mix_weights(chi_l)")
    state_homes = pl.state_bonds + (["wr", "wi"] if pl.mix else [])
    body += _np_lines([f"{pl.home[x]} = np.zeros(A.shape)" for x in state_homes + pl.work], i4)
    if pl.sums:
        body += ["    for m in range(1, alpha + 1):", "        cl = chi_l[m - 1]", "        if cl == 0.0:",
                 "            continue"] + _np_reads(_needs(pl.sums), ts, i8) + _np_lines(pl.sums, i8)
    if pl.mix:
        body += ["    for m in range(1, 2 * alpha + 1):", "        wm = wmix[m]", "        if wm == 0.0:",
                 "            continue"] + _np_reads(_needs(pl.mix_sums), ts, i8) + _np_lines(pl.mix_sums, i8)
    body += _np_lines(pl.field_lines, i4)
    if pl.field_sums or pl.nl_sums:
        body += ["    for m in range(1, alpha + 1):"]
        for chi, name, lines in (("chi_l", "cl", pl.field_sums), ("chi_nl", "cnl", pl.nl_sums)):
            if lines:
                body += [f"        {name} = {chi}[m - 1]", f"        if {name} != 0.0:"]
                body += _np_reads(_needs(lines), ts, " " * 12) + _np_lines(lines, " " * 12)
    body += _np_lines(pl.final, i4)
    if not pl.two:
        body.append("    g2r, g2i = np.zeros(A.shape), np.zeros(A.shape)")
    body.append("    return g1r + 1j * g1i, g2r + 1j * g2i")
    return "\n\n\n" + "\n".join(body) + "\n"


def _pack_source(kname: str, rows: _Rows) -> str:
    lines = ["", "",
             f"def pack_{kname}(Lam: Any, mu: Any, zeta: Any, Theta: Any, sigma: Any, sign: Any, chi_l: Any = (),",
             '              boundary: str = "fixed") -> Any:',
             f'    """Rows of ``{kname}_rhs``: shape ({len(rows.exprs)}, N), float64; for arrays of B chains (Lam,'
             f' mu, zeta (B, N), Theta, sigma, sign (B, 1)) shape ({len(rows.exprs)}, B, N); ``chi_l`` and'
             ' ``boundary`` those of the batch."""',
             "    Lam = np.asarray(Lam, dtype=float)",
             f"    out = np.empty(({len(rows.exprs)},) + Lam.shape)"]
    for i, (e, p) in enumerate(zip(rows.exprs, rows.parts, strict=True)):
        lines.append(f"    out[{i}] = {_row_code(e, True)}  # {p}")
    lines.append("    return out")
    return "\n".join(lines) + "\n"


KERNELS = (("order1", "printed", 1), ("order2_printed", "printed", 2), ("order2_derived", "derived", 2))


def kernel_source(tables: dict[str, TermSet]) -> str:
    text = _KERNEL_HEAD.format(first=first_line("codegen")) + en.SITE_HELPER
    nrows: dict[str, int] = {}
    scratch: dict[str, int] = {}
    work: dict[str, int] = {}
    for kname, tname, order in KERNELS:
        src, rows, plan = kernel_source_one(kname, tables[tname], order)
        text += src + _pack_source(kname, rows) + numpy_twin_source(kname, tables[tname], order, rows, plan)
        nrows[kname] = len(rows.exprs)
        scratch[kname] = plan.n_scratch
        work[kname] = len(plan.work)
    text += "\n\n#: rows of the packed parameters of each kernel\n"
    text += "N_ROWS = {" + ", ".join(f"{k!r}: {v}" for k, v in nrows.items()) + "}\n"
    text += "#: rows of ``S`` (scratch[0], shape (rows, N, W)) each kernel uses: its fields and bond sums\n"
    text += "SCRATCH_ROWS = {" + ", ".join(f"{k!r}: {v}" for k, v in scratch.items()) + "}\n"
    text += "#: rows of ``work`` (scratch[1], shape (rows, W)) each kernel uses: the fields' bond sums\n"
    text += "WORK_ROWS = {" + ", ".join(f"{k!r}: {v}" for k, v in work.items()) + "}\n"
    return text


# --- the lattice ------------------------------------------------------------------------------
_LATTICE = '''{first}"""The lattice forces of Eq. "Eq mec normalizada", numpy and compiled, from one form.

Generated from ``derive/paper.py`` (``LATTICE_SITE``, ``LATTICE_LIN``, ``LATTICE_NL``):

    u'' = -u - eps [F_site + sum_k chi_l^(k) sum_(+-) F_lin(d)] - eps^2 sum_k chi_nl^(k) sum_(+-) F_nl(d)
          - K_n cos(Theta t),   F_site = {site},  F_lin = {lin},  F_nl = {nl},

with d = u_n - u_{{n+-k}} (``equations/coupling.py``: fixed ends u = 0 outside, free ends no
spring, periodic). ``lattice_rhs`` is the lane-innermost kernel of ``equations/kernels.py``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..jit import njit
from .coupling import neighbour_difference
from .lanes import neighbour

#: Rows of ``work`` (scratch[1], shape (rows, W)) that :func:`lattice_rhs` uses.
WORK_ROWS = 2


def site_force(u: Any, v: Any, zeta: Any, mu: Any, sign: float) -> Any:
    """F_site = {site}."""
    return {site_np}


def coupling_force(u: np.ndarray, chi_l: Any, chi_nl: Any, boundary: str, eps_nl: float) -> np.ndarray:
    """sum_k chi_l^(k) sum_(+-) F_lin(d) + eps_nl sum_k chi_nl^(k) sum_(+-) F_nl(d), d = u_n - u_{{n+-k}}."""
    out = np.zeros_like(u)
    for k, (cl, cnl) in enumerate(zip(chi_l, chi_nl, strict=False), start=1):
        if cl == 0.0 and cnl == 0.0:
            continue
        dp = neighbour_difference(u, k, boundary, +1)
        dm = neighbour_difference(u, k, boundary, -1)
        if cl != 0.0:
            out += cl * ({lin_p} + {lin_m})
        if cnl != 0.0:
            out += eps_nl * cnl * ({nl_p} + {nl_m})
    return out


@njit(refcount=False)
def lattice_rhs(t: Any, y: Any, P: Any, shared: Any, scratch: Any, out: Any) -> None:
    """Eq. "Eq mec normalizada" for a lane group: t (W,), y (2N, W) [u; u'], P (5, N, W) rows
    zeta_eps, mu, K, eps, Theta; ``shared`` and ``scratch`` as ``equations/kernels.py`` says
    (:data:`WORK_ROWS` rows of its ``work`` are used); out (2N, W) written."""
    _model, chi_l, chi_nl, _wmix, sign, bc = shared
    work = scratch[1]
    n_par = P.shape[0]
    eps = P[n_par - 2, 0]
    Theta = P[n_par - 1, 0]
    n2, W = y.shape
    N = n2 // 2
    alpha = chi_l.size
    if W == 1:
        # One lane (a single trajectory): the coupling accumulates in out[N + n] site by site, k by
        # k, the interior sites (both neighbours inside the chain) in loops over the sites that
        # vectorize, the sites within k of an end through neighbour(); every site adds the same
        # terms in the same order as the lane loop below (bitwise the same result); a 500-period
        # run of paper-hardening takes 13 % less time than with the site-by-site loop.
        c0 = math.cos(Theta[0] * t[0])
        e0 = eps[0]
        for n in range(N):
            out[N + n, 0] = 0.0
        for k in range(1, alpha + 1):
            cl = chi_l[k - 1]
            cnl = chi_nl[k - 1]
            if cl == 0.0 and cnl == 0.0:
                continue
            ecnl = e0 * cnl
            lo = min(k, N)
            hi = max(N - k, lo)
            if cnl == 0.0:
                for n in range(lo, hi):
                    u = y[n, 0]
                    dp = u - y[n + k, 0]
                    dm = u - y[n - k, 0]
                    out[N + n, 0] += cl * ({lin_p} + {lin_m})
            else:
                for n in range(lo, hi):
                    u = y[n, 0]
                    dp = u - y[n + k, 0]
                    dm = u - y[n - k, 0]
                    cp = out[N + n, 0] + cl * ({lin_p} + {lin_m})
                    out[N + n, 0] = cp + ecnl * ({nl_p} + {nl_m})
            for e in range(lo + N - hi):
                n = e if e < lo else hi + e - lo
                u = y[n, 0]
                jp, wsp, wnp = neighbour(n, k, N, bc, 1)
                jm, wsm, wnm = neighbour(n, k, N, bc, -1)
                dp = wsp * u - wnp * y[jp, 0]
                dm = wsm * u - wnm * y[jm, 0]
                cp = out[N + n, 0] + cl * ({lin_p} + {lin_m})
                if cnl != 0.0:
                    cp += ecnl * ({nl_p} + {nl_m})
                out[N + n, 0] = cp
        for n in range(N):
            u = y[n, 0]
            v = y[N + n, 0]
            zeta = P[0, n, 0]
            mu = P[1, n, 0]
            out[n, 0] = v
            out[N + n, 0] = -u - e0 * (({site_np}) + out[N + n, 0]) - P[2, n, 0] * c0
        return
    cth = work[0]
    coup = work[1]
    for b in range(W):
        cth[b] = math.cos(Theta[b] * t[b])
    for n in range(N):
        for b in range(W):
            coup[b] = 0.0
        for k in range(1, alpha + 1):
            cl = chi_l[k - 1]
            cnl = chi_nl[k - 1]
            if cl == 0.0 and cnl == 0.0:
                continue
            jp, wsp, wnp = neighbour(n, k, N, bc, 1)
            jm, wsm, wnm = neighbour(n, k, N, bc, -1)
            if cnl == 0.0:
                for b in range(W):
                    u = y[n, b]
                    dp = wsp * u - wnp * y[jp, b]
                    dm = wsm * u - wnm * y[jm, b]
                    coup[b] += cl * ({lin_p} + {lin_m})
            else:
                for b in range(W):
                    ecnl = eps[b] * cnl
                    u = y[n, b]
                    dp = wsp * u - wnp * y[jp, b]
                    dm = wsm * u - wnm * y[jm, b]
                    coup[b] += cl * ({lin_p} + {lin_m})
                    coup[b] += ecnl * ({nl_p} + {nl_m})
        for b in range(W):
            u = y[n, b]
            v = y[N + n, b]
            zeta = P[0, n, b]
            mu = P[1, n, b]
            out[n, b] = v
            out[N + n, b] = -u - eps[b] * (({site_np}) + coup[b]) - P[2, n, b] * cth[b]
'''


def lattice_source() -> str:
    """``equations/lattice_terms.py``: numpy forces and the compiled lattice kernel, one form."""
    from . import paper

    allowed = {paper.u, paper.v, zeta, mu, sign}
    if not (paper.LATTICE_SITE.free_symbols <= allowed and paper.LATTICE_LIN.free_symbols <= {paper.du}
            and paper.LATTICE_NL.free_symbols <= {paper.du}):
        raise CodegenError("the lattice form depends on more than u, u', zeta, mu, sign and the elongation")

    def at(e: sp.Expr, d: str) -> str:
        return "(" + _kpy(e.xreplace({paper.du: sp.Symbol(d, real=True)})) + ")"

    return _LATTICE.format(first=first_line("codegen"), site=sp.sstr(paper.LATTICE_SITE), lin=sp.sstr(paper.LATTICE_LIN),
                           nl=sp.sstr(paper.LATTICE_NL), site_np=_kpy(paper.LATTICE_SITE),
                           lin_p=at(paper.LATTICE_LIN, "dp"), lin_m=at(paper.LATTICE_LIN, "dm"),
                           nl_p=at(paper.LATTICE_NL, "dp"), nl_m=at(paper.LATTICE_NL, "dm"))


# --- all generated modules -------------------------------------------------------------------
def generated_sources(alpha: int = 2) -> dict[Path, str]:
    """{path: text} of every generated module, as the engine produces them now."""
    from . import paper, resonances

    der, pr = derived_terms(alpha), printed_terms()
    printed = numpy_source(pr, "G1_printed", "G2_printed", "The paper's printed amplitude equations.", parts=True)
    printed += coefficient_source(paper.L_COEFFICIENTS, paper.L_ARGUMENTS)
    derived = numpy_source(der, "G1_derived", "G2_derived", "The derived amplitude equations.", alpha=alpha)
    return {
        EQUATIONS / "derived.py": derived,
        EQUATIONS / "printed.py": printed,
        EQUATIONS / "jacobians.py": jacobian_source([pr, der]),
        EQUATIONS / "compiled.py": kernel_source({"printed": pr, "derived": der}),
        EQUATIONS / "lattice_terms.py": lattice_source(),
        EQUATIONS / "resonances_generated.py": resonances.generated_source(alpha),
    }


def write_all(directory: str | Path | None = None, alpha: int = 2) -> list[Path]:
    """Write every generated module (into ``directory``, default the package's ``equations/``)."""
    out = []
    for path, text in generated_sources(alpha).items():
        target = Path(directory) / path.name if directory is not None else path
        write_text(target, text)
        out.append(target)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    directory = argv[0] if argv else None
    t = time.perf_counter()
    for p in write_all(directory):
        print(f"wrote {p}")
    print(f"in {time.perf_counter() - t:.2f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
