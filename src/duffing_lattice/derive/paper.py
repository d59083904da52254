"""The paper's printed amplitude equations, written once, as a term table (SymPy).

This is the single authored form of Eq. "Seculares_1" (G1) and of the order-2 terms of Eq.
"soliton" with the coefficients of Appendix table "auxiliares_sec_2" (``terms="paper"``). Every
other form is produced from it by :mod:`.codegen`: the numpy right-hand side
(``equations/printed.py``), the compiled kernel (``equations/compiled.py``) and the Wirtinger
Jacobian used by Newton (``equations/jacobians.py``); :mod:`.check` compares the derivation
with it.

Per-bond form (``engine.BondForm``): with the bond differences ``dX = X_n - X_{n+-k}``,
``Delta_k{X} = dX(+) + dX(-)``, so a term ``c Delta_k{X}`` is the per-bond term ``c dX``. The
printed ``Delta_k{A |A|^2}`` and ``Delta_k{mu A}`` are bond differences of the on-site fields
``C = A^2 conj(A)`` and ``M = mu A``; ``F_chi_l chi_l`` is linear in A and kept as its weights
(``equations.coupling.mix_weights``).
"""

from __future__ import annotations

import sympy as sp

from .engine import PLAIN, BondForm, Theta, sigma

I = sp.I  # noqa: E741 - the imaginary unit, as in engine.py
B, Bb, dB, dBb, dLam = (PLAIN[x] for x in ("B", "Bb", "dB", "dBb", "dLam"))
Lam, mu, zeta, sign = (PLAIN[x] for x in ("Lam", "mu", "zeta", "sign"))
C, dC = sp.Symbol("C"), sp.Symbol("dC")
M, dM = sp.Symbol("M"), sp.Symbol("dM")

_d = Theta**2 - 1

#: Appendix table "auxiliares_sec_2": the on-site coefficients L1..L5.
L_COEFFICIENTS: dict[str, sp.Expr] = {
    "L1": 3 * Lam**3 * (Theta**2 - 3 * Theta + 18) / (4 * Theta * (Theta - 3)),
    "L2": (-3 * Lam**5 * (Theta**2 - 7) / (2 * _d)
           + sign * (I * Lam**3 * zeta * (Theta**2 + 12 * Theta - 1) / (2 * _d) - Lam**3 * sigma / 2
                     - Lam**3 * mu * (Theta**2 - 13) / (4 * _d))),
    "L3": -3 * Lam**3 * (Theta**2 - 19) / (2 * _d),
    "L4": (sign * 3 * Lam**2 * mu * (5 - Theta**2) / _d - 9 * Lam**4 * (2 * Theta**2 - 11) / (2 * _d)
           - zeta**2 - mu**2 / 4),
    "L5": (-9 * Lam**2 * (Theta**4 - 22 * Theta**2 + 69) / ((Theta**2 - 9) * (Theta**2 - 1))
           + sign * (-3 * I * zeta - sp.Rational(3, 2) * mu)),
}
#: Arguments of the numpy coefficient functions generated from :data:`L_COEFFICIENTS`.
L_ARGUMENTS: dict[str, tuple[str, ...]] = {
    "L1": ("Lam", "Theta"), "L2": ("Lam", "mu", "zeta", "Theta", "sigma", "sign"), "L3": ("Lam", "Theta"),
    "L4": ("Lam", "mu", "zeta", "Theta", "sign"), "L5": ("Lam", "mu", "zeta", "Theta", "sign"),
}
L1, L2, L3, L4, L5 = (L_COEFFICIENTS[f"L{i}"] for i in range(1, 6))

#: Eq. "Seculares_1" in the rotating frame:
#: G1 = +-Lambda^3 +- 3 |A|^2 A + (+-6 Lambda^2 + 2 i zeta + mu - 2 sigma) A + sum_k chi_l^(k) Delta_k{A}.
G1 = BondForm(local=sign * Lam**3 + 3 * sign * B**2 * Bb + (6 * sign * Lam**2 + 2 * I * zeta + mu - 2 * sigma) * B,
              lin=dB, nl=sp.Integer(0))

#: G2 = L1 A^2 + L2 + L3 |A|^2 + L4 A + L5 |A|^2 A - 15 |A|^4 A / 8 + F_chi_l + F_chi_l_chi_l + F_chi_nl.
G2 = BondForm(
    local=(L1 * B**2 + L2 + L3 * B * Bb + L4 * B + L5 * B**2 * Bb - sp.Rational(15, 8) * B**3 * Bb**2),
    # F_chi_l^(k) = +-(3 A^2 Delta_k{conj A}/4 - 3 Delta_k{A|A|^2}/4 - 3 |A|^2 Delta_k{A}/2 - 3 Lambda^2 Delta_k{A})
    #               - mu Delta_k{A}/4 - Delta_k{mu A}/4
    lin=(sign * (sp.Rational(3, 4) * B**2 * dBb - sp.Rational(3, 4) * dC - sp.Rational(3, 2) * B * Bb * dB
                 - 3 * Lam**2 * dB) - mu * dB / 4 - dM / 4),
    # F_chi_nl^(k) = 3 (A_n - A_{n+-k})^2 conj(A_n - A_{n+-k})
    nl=3 * dB**2 * dBb,
)

#: On-site fields whose bond differences enter G2 (name: (symbol, difference symbol, value)).
FIELDS = {"C": (C, dC, B**2 * Bb), "M": (M, dM, mu * B)}

#: G2 contains F_chi_l chi_l = sum_m w_m Delta_m{A} (weights ``mix_weights(chi_l)``, m <= 2 alpha).
MIX = True


# --- the lattice itself: Eq. "Eq mec normalizada" -----------------------------------------------
#: u'' + u + eps [F_site + sum_k chi_l^(k) sum_(+-) F_lin(d)] + eps^2 sum_k chi_nl^(k) sum_(+-) F_nl(d)
#: = -K_n cos(Theta t), with d = u_n - u_{n+-k} the spring elongations (``equations/coupling.py``).
u, v, du = sp.Symbol("u", real=True), sp.Symbol("v", real=True), sp.Symbol("du", real=True)
LATTICE_SITE = 2 * zeta * v + sign * u**3 + mu * u
LATTICE_LIN = du
LATTICE_NL = du**3
