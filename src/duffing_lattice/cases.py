"""Cases in the paper's own units, and the named presets of its figures.

A *case* is a flat mapping of the quantities the paper's captions give: ``f0`` in Hz (or
``omega0`` in rad/s), ``zeta`` as a ratio, ``beta`` in N/(kg m^3), couplings and disorder as
fractions of omega0^2 (nonlinear couplings as fractions of beta), ``F`` in m/s^2, and ``Theta``
(or ``Omega`` in rad/s). :func:`case_to_physical` turns it into :class:`PhysicalParameters`.
"""

from __future__ import annotations

import copy
import math
import numbers
from typing import Any, Mapping

import numpy as np

from .params import Chain, ParameterError, PhysicalParameters, close_match

#: The largest chain a case may ask for, and the memory its states take per site: the integrators
#: keep a few dozen length-N double arrays (DOP853 stages, a batch of states) and the stored
#: histories more; beyond this the run cannot fit in a workstation's memory anyway.
MAX_SITES = 1_000_000
BYTES_PER_SITE = 8 * 64


def _gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB"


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


#: Pairs of alternative keys: a case gives at most one of each (the paper's unit or its SI twin).
ALTERNATIVES = (("f0", "omega0"), ("Theta", "Omega"))

#: Keys that are lists of numbers (a string there is an error, not a sequence of characters).
LIST_KEYS = ("C_l", "C_nl", "f")


def preset_case(name: str) -> dict[str, Any]:
    """The full case mapping of a named preset."""
    if not isinstance(name, str):
        raise ParameterError([("preset", f"must be a preset name (a string), got {name!r}; known: {sorted(PRESETS)}")])
    if name not in PRESETS:
        raise ParameterError([("preset", f"unknown preset {name!r}; known: {sorted(PRESETS)}"
                               + close_match(name, PRESETS))])
    case = copy.deepcopy(CASE_DEFAULTS)
    case.update(PRESETS[name])
    return case


def merge_case(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated with ``overrides``; every unknown key is reported at once."""
    bad = [(k, "unknown case parameter" + close_match(str(k), CASE_DEFAULTS)) for k in overrides
           if k not in CASE_DEFAULTS]
    # Two alternative keys in one set of overrides contradict each other: neither silently wins.
    bad += [(f"{a}/{b}", f"give one of {a} and {b}, not both (got {a} = {overrides[a]!r}, {b} = {overrides[b]!r})")
            for a, b in ALTERNATIVES
            if overrides.get(a) is not None and overrides.get(b) is not None]
    if bad:
        raise ParameterError(bad)
    case = dict(base)
    case.update(overrides)
    # Setting one of two alternative keys clears the other, so that overrides win over the base.
    for a, b in ALTERNATIVES:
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
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            problems.append((name, f"must be a number, got {v!r}"))
            return None
        return float(v)

    def positive(name: str, unit: str) -> float | None:
        # Checked here, under the user's key, so that a bad Theta is not reported as "Omega".
        v = num(name)
        if v is not None and not (math.isfinite(v) and v > 0):
            problems.append((name, f"must be a finite number > 0{unit}, got {case[name]!r}"))
            return None
        return v

    N = case["N"]
    if isinstance(N, numbers.Integral) and not isinstance(N, bool):
        N = int(N)          # numpy integers are integers
    if isinstance(N, bool) or not isinstance(N, int) or N < 1:
        problems.append(("N", f"must be an integer >= 1, got {N!r}"))
        N = 1
    elif N > MAX_SITES:
        problems.append(("N", f"must be at most {MAX_SITES} sites (a chain of {N} needs about "
                              f"{_gib(N * BYTES_PER_SITE)} of memory for its states alone), got {N}"))
        N = 1
    for key in LIST_KEYS:
        if isinstance(case[key], (str, bytes, Mapping)):
            problems.append((key, f"must be a list of numbers, got {case[key]!r}"))
            case[key] = None
    if case["omega0"] is not None:
        omega0 = positive("omega0", " (rad/s)")
    else:
        f0 = positive("f0", " (Hz)")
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
    if beta is not None and not (math.isfinite(beta) and beta >= 0):
        problems.append(("beta", f"must be a finite number >= 0 (N/(kg m^3)); use sign=-1 for softening, "
                                 f"got {case['beta']!r}"))
        beta = None
    # An explicit list gives one coupling per neighbour k = 1..alpha: a list of another length
    # would override alpha, or be padded with zeros, without a word.
    for key in ("C_l", "C_nl"):
        # (a value that is not a list is reported below as one)
        if isinstance(case[key], (list, tuple, np.ndarray)) and len(case[key]) != alpha:
            n = len(case[key])
            problems.append((key, f"has {n} {'entry' if n == 1 else 'entries'} (k = 1..{n}) but alpha = {alpha}: "
                                  f"give alpha = {n}, or {alpha} {'entry' if alpha == 1 else 'entries'}"))
    C_l_rel = case["C_l"] if case["C_l"] is not None else _law(num("C_l1") or 0.0, alpha, law)
    C_nl_rel = case["C_nl"] if case["C_nl"] is not None else _law(num("C_nl1") or 0.0, alpha, law)
    if case["f"] is not None:
        f_rel = case["f"]
    else:
        d = num("disorder")
        if d is not None and not math.isfinite(d):
            problems.append(("disorder", f"must be a finite number (a fraction of omega0^2), got {case['disorder']!r}"))
            d = None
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
        Omega = positive("Omega", " (rad/s)")
    else:
        Th = positive("Theta", "")
        Omega = None if Th is None or omega0 is None else Th * omega0
    f: Any
    C_l: tuple[float, ...] = ()
    C_nl: tuple[float, ...] = ()
    f = 0.0
    # Overflow here gives inf, which the checks below report; no RuntimeWarning before the error.
    with np.errstate(all="ignore"):
        for key, rel, scale in (("C_l", C_l_rel, w2), ("C_nl", C_nl_rel, beta or 0.0)):
            try:
                vals = tuple(float(c) * scale for c in (rel if rel is not None else ()))
            except (TypeError, ValueError) as exc:
                problems.append((key, f"must be a list of numbers ({exc})"))
                continue
            if key == "C_l":
                C_l = vals
            else:
                C_nl = vals
        try:
            f = np.asarray(f_rel if f_rel is not None else 0.0, dtype=float) * w2
        except (TypeError, ValueError) as exc:
            problems.append(("f", f"must be a number or a list of numbers ({exc})"))
            f = 0.0
    if not any(n in ("N", "alpha") for n, _ in problems) and alpha >= N and any(c != 0 for c in C_l + C_nl):
        # the user's key (PhysicalParameters names its coupling list C_l)
        problems.append(("alpha", f"coupling order alpha = {alpha} must be < N = {N}: set alpha to at most {N - 1}"))
    flagged = {name for name, _ in problems}
    # A bad user key implies bad derived fields: report the user's key only.
    derived = {"f0": {"omega0", "Omega", "C_l", "f"}, "omega0": {"Omega", "C_l", "f"},
               "Theta": {"Omega"}, "beta": {"C_nl"}, "disorder": {"f"}, "alpha": {"C_l", "C_nl"}}
    for user_key, fields in derived.items():
        if user_key in flagged:
            flagged |= fields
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
    """Dimensionless chain of a case.

    A valid case whose scaling leaves the double range (``eps = 1e-300``) is reported under
    ``eps`` (every scaled field divides by it), not under the chain's field names.
    """
    phys = case_to_physical(case)
    with np.errstate(all="ignore"):
        try:
            return phys.to_chain()
        except ParameterError as exc:
            # A problem of a case key itself (beta = 0 has no dimensionless form) is named after
            # that key (it was reported under eps, with beta's message in parentheses).
            own = [(n, m) for n, m in exc.problems if n in CASE_DEFAULTS]
            if own:
                raise ParameterError(own) from None
            # Every dimensionless field divides by eps (and K, chi_nl by sqrt(beta eps)): name eps.
            scaled = "; ".join(f"{n}: {m}" for n, m in exc.problems)
            raise ParameterError([("eps", f"eps = {phys.eps!r} scales the chain out of the floating-point "
                                   f"range with F = {case.get('F', CASE_DEFAULTS['F'])!r} ({scaled})")]) from None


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
