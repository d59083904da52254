"""Cases in the paper's own units, and the named presets of its figures.

A *case* is a flat mapping of the quantities the paper's captions give: ``f0`` in Hz (or
``omega0`` in rad/s), ``zeta`` as a ratio, ``beta`` in N/(kg m^3), couplings and disorder as
fractions of omega0^2 (nonlinear couplings as fractions of beta), ``F`` in m/s^2, and ``Theta``
(or ``Omega`` in rad/s). :func:`case_to_physical` turns it into :class:`PhysicalParameters`.
"""

from __future__ import annotations

import copy
import math
from typing import Any, Mapping

import numpy as np

from .params import Chain, ParameterError, PhysicalParameters, close_match

#: Every key a case accepts, with its default (the paper's reference case, hardening).
CASE_DEFAULTS: dict[str, Any] = {
    "N": 41,
    "f0": 100.0,            # Hz; omega0 = 2 pi f0 (model notes: "omega0 = 100 Hz")
    "omega0": None,         # rad/s, alternative to f0
    "zeta": 0.3 / 100,      # damping ratio, scalar or per site
    "beta": 2.5e9,          # N/(kg m^3), k_nl/m
    "sign": 1,              # +1 / "hardening", -1 / "softening"
    "eps": 0.01,
    "alpha": 3,             # coupling order
    "C_l1": 0.025,          # C_l^(1) / omega0^2
    "C_l": None,            # explicit list C_l^(k) / omega0^2, k = 1..alpha (overrides C_l1)
    "C_nl1": 0.0,           # C_nl^(1) / beta
    "C_nl": None,           # explicit list C_nl^(k) / beta (overrides C_nl1)
    "coupling_law": "inverse-square",  # C^(k) = C^(1) / k^2 (paper), or "equal"
    "disorder": -0.05,      # f(n) / omega0^2 at the disordered site(s)
    "disorder_site": None,  # 0-based index or list; default the centre N // 2
    "f": None,              # explicit per-site f(n) / omega0^2 (overrides disorder)
    "F": 700.0,             # base acceleration amplitude, m/s^2, scalar or per site
    "Theta": 0.336,         # Omega / omega0
    "Omega": None,          # rad/s, alternative to Theta
    "boundary": "fixed",
}

PRESETS: dict[str, dict[str, Any]] = {
    "paper-hardening": {"sign": 1, "Theta": 0.336},
    "paper-softening": {"sign": -1, "Theta": 0.312},
    # Section 3: the isolated oscillator (no coupling, no disorder).
    "one-dof-hardening": {"N": 1, "alpha": 0, "disorder": 0.0, "sign": 1, "Theta": 0.336},
    "one-dof-softening": {"N": 1, "alpha": 0, "disorder": 0.0, "sign": -1, "Theta": 0.33, "F": 400.0},
}

COUPLING_LAWS = ("inverse-square", "equal")


def preset_case(name: str) -> dict[str, Any]:
    """The full case mapping of a named preset."""
    if name not in PRESETS:
        raise ParameterError([("preset", f"unknown preset {name!r}; known: {sorted(PRESETS)}"
                               + close_match(name, PRESETS))])
    case = copy.deepcopy(CASE_DEFAULTS)
    case.update(PRESETS[name])
    return case


def merge_case(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated with ``overrides``; every unknown key is reported at once."""
    bad = [(k, "unknown case parameter" + close_match(k, CASE_DEFAULTS)) for k in overrides
           if k not in CASE_DEFAULTS]
    if bad:
        raise ParameterError(bad)
    case = dict(base)
    case.update(overrides)
    # Setting one of two alternative keys clears the other, so that overrides win.
    for a, b in (("f0", "omega0"), ("Theta", "Omega")):
        if a in overrides and overrides[a] is not None and b not in overrides:
            case[b] = None
        if b in overrides and overrides[b] is not None and a not in overrides:
            case[a] = None
    return case


def _sign(value: Any) -> Any:
    if isinstance(value, str):
        return {"hardening": 1, "softening": -1, "+1": 1, "-1": -1}.get(value.lower(), value)
    return value


def _law(C1: float, alpha: int, law: str) -> list[float]:
    if law == "inverse-square":
        return [C1 / k**2 for k in range(1, alpha + 1)]
    return [C1] * alpha


def case_to_physical(case: Mapping[str, Any]) -> PhysicalParameters:
    """Physical parameters (SI) of a case; reports every bad key or value in one error."""
    case = merge_case(CASE_DEFAULTS, case)
    problems: list[tuple[str, str]] = []

    def num(name: str) -> float | None:
        v = case[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            problems.append((name, f"must be a number, got {v!r}"))
            return None
        return float(v)

    N = case["N"]
    if isinstance(N, bool) or not isinstance(N, int) or N < 1:
        problems.append(("N", f"must be an integer >= 1, got {N!r}"))
        N = 1
    if case["omega0"] is not None:
        omega0 = num("omega0")
    else:
        f0 = num("f0")
        omega0 = None if f0 is None else 2.0 * math.pi * f0
    alpha = case["alpha"]
    if isinstance(alpha, bool) or not isinstance(alpha, int) or alpha < 0:
        problems.append(("alpha", f"must be an integer >= 0, got {alpha!r}"))
        alpha = 0
    law = case["coupling_law"]
    if law not in COUPLING_LAWS:
        problems.append(("coupling_law", f"must be one of {COUPLING_LAWS}, got {law!r}"))
        law = "inverse-square"
    beta = num("beta")
    C_l_rel = case["C_l"] if case["C_l"] is not None else _law(num("C_l1") or 0.0, alpha, law)
    C_nl_rel = case["C_nl"] if case["C_nl"] is not None else _law(num("C_nl1") or 0.0, alpha, law)
    if case["f"] is not None:
        f_rel = case["f"]
    else:
        d = num("disorder")
        f_rel = np.zeros(N)
        sites = case["disorder_site"]
        sites = [N // 2] if sites is None else np.atleast_1d(sites).tolist()
        for s in sites:
            if isinstance(s, bool) or not isinstance(s, int) or not (0 <= s < N):
                problems.append(("disorder_site", f"must be a site index in 0..{N - 1}, got {s!r}"))
            elif d is not None:
                f_rel[s] = d
    w2 = (omega0 or 2.0 * math.pi) ** 2
    if case["Omega"] is not None:
        Omega = num("Omega")
    else:
        Th = num("Theta")
        Omega = None if Th is None or omega0 is None else Th * omega0
    f: Any
    try:
        C_l = tuple(float(c) * w2 for c in C_l_rel)
        C_nl = tuple(float(c) * (beta or 0.0) for c in C_nl_rel)
        f = np.asarray(f_rel, dtype=float) * w2
    except (TypeError, ValueError) as exc:
        problems.append(("C_l/C_nl/f", f"must be lists of numbers ({exc})"))
        C_l, C_nl, f = (), (), 0.0
    flagged = {name for name, _ in problems}
    # Build even when some fields failed, with neutral stand-ins, so that one error lists all.
    try:
        params = PhysicalParameters(
            N=N, omega0=omega0 if omega0 is not None else 1.0, zeta=case["zeta"],
            beta=beta if beta is not None else 0.0, sign=_sign(case["sign"]), eps=case["eps"],
            C_l=C_l, C_nl=C_nl, f=f, F=case["F"], Omega=Omega if Omega is not None else 1.0,
            boundary=case["boundary"])
    except ParameterError as exc:
        skip_lengths = "N" in flagged
        problems += [(n, m) for n, m in exc.problems
                     if n not in flagged and not (skip_lengths and ("length N" in m or "< N" in m))]
    if problems:
        raise ParameterError(problems)
    return params


def case_to_chain(case: Mapping[str, Any]) -> Chain:
    """Dimensionless chain of a case."""
    return case_to_physical(case).to_chain()


def preset(name: str, **overrides: Any) -> Chain:
    """The dimensionless chain of a named preset, with optional case overrides.

    Examples
    --------
    >>> chain = preset("paper-hardening")
    >>> chain.N, chain.sign, chain.disordered_site
    (41, 1, 20)
    >>> round(float(chain.K[0]), 3), round(float(chain.mu[20]), 12), round(chain.chi_l[0], 12)
    (1.411, -5.0, 2.5)

    The scaling divides by eps omega0^2 in floating point, so mu(20) is -5 to rounding
    (-5.000000000000001), not exactly; hence the rounding above.
    """
    return case_to_chain(merge_case(preset_case(name), overrides))
