"""Pieces several studies share: the regime presets, many steady states at once, colour maps."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ..cases import case_to_chain, merge_case, preset_case
from ..params import Chain
from ..solvers.run import steady_state, steady_states
from .base import STATUS_CODES

REGIMES = ("hardening", "softening")
#: The paper's colour convention: viridis for hardening, plasma for softening.
CMAPS = {"hardening": "viridis", "softening": "plasma", 1: "viridis", -1: "plasma"}


def regime_chain(regime: str, case: Mapping[str, Any] | None = None, **overrides: Any) -> Chain:
    """The paper's preset of a regime with case overrides (paper units, see ``cases.py``)."""
    base = preset_case(f"paper-{regime}")
    merged = merge_case(base, dict(case or {}))
    merged = merge_case(merged, overrides)
    return case_to_chain(merged)


def _batch_key(c: Chain) -> tuple:
    return (c.N, c.chi_l, c.chi_nl, c.sign, c.eps, c.Theta, c.boundary)


def solve_many(chains: Sequence[Chain], *, model: str = "order2", terms: str = "derived", A0: Any = "rest",
               t_max: float | None = None, backend: str = "fast", rtol: float = 1e-6, atol: float = 1e-8,
               A0s: Sequence[Any] | None = None) -> dict[str, np.ndarray]:
    """Steady states of many chains of one N; arrays stacked over the first axis.

    On the fast path, chains that share couplings, sign, eps, Theta and boundary are integrated
    as one batch (the compiled DOP853 of ``solvers/batched.py``). Returns ``status`` (int8 codes),
    ``A`` (complex, (B, N)), ``u_amplitude``, ``E_c`` (B, N), ``t_end``, ``nfev`` (B,).
    """
    B = len(chains)
    N = chains[0].N if B else 0
    out = {"status": np.empty(B, np.int8), "A": np.empty((B, N), complex), "u_amplitude": np.empty((B, N)),
           "E_c": np.empty((B, N)), "t_end": np.empty(B), "nfev": np.empty(B, np.int64)}
    a0s = list(A0s) if A0s is not None else [A0] * B
    results: dict[int, Any] = {}
    if backend == "fast" and model in ("order1", "order2") and B:
        groups: dict[tuple, list[int]] = {}
        for i, c in enumerate(chains):
            groups.setdefault(_batch_key(c), []).append(i)
        for idx in groups.values():
            try:
                res = steady_states([chains[i] for i in idx], model, A0s=[a0s[i] for i in idx], t_max=t_max,
                                    rtol=rtol, atol=atol, terms=terms)
            except Exception:  # fall back to one at a time, so that one bad sample stays one
                continue
            results.update(zip(idx, res))
    for i, c in enumerate(chains):
        s = results.get(i)
        if s is None:
            try:
                s = steady_state(c, model, A0=a0s[i], t_max=t_max, terms=terms, backend=backend, rtol=rtol, atol=atol)
            except Exception:  # a single bad sample is recorded, never fatal
                out["status"][i] = STATUS_CODES["failed"]
                out["A"][i] = np.nan
                out["u_amplitude"][i] = out["E_c"][i] = out["t_end"][i] = np.nan
                out["nfev"][i] = -1
                continue
        out["status"][i] = STATUS_CODES[s.status]
        out["A"][i] = s.A
        out["u_amplitude"][i] = s.u_amplitude
        out["E_c"][i] = s.E_c
        out["t_end"][i] = s.t_end
        out["nfev"][i] = s.nfev
    return out


def theta_range_problems(cfg: Mapping[str, Any]) -> list[tuple[str, str]]:
    """Check ``Theta_range_<regime>`` = [low, high] (low < high) and ``n_Theta`` >= 2."""
    p = []
    if cfg.get("n_Theta", 2) < 2:
        p.append(("n_Theta", f"must be >= 2 (an empty or single-point range), got {cfg['n_Theta']}"))
    for r in REGIMES:
        key = f"Theta_range_{r}"
        if key in cfg:
            lo, hi = cfg[key]
            if not lo < hi:
                p.append((key, f"must be [low, high] with low < high, got {[lo, hi]}"))
    return p


def theta_grid(cfg: Mapping[str, Any], regime: str) -> np.ndarray:
    """The Theta grid of a regime: ``n_Theta`` points over ``Theta_range_<regime>``."""
    lo, hi = cfg[f"Theta_range_{regime}"]
    return np.linspace(lo, hi, cfg["n_Theta"])


def disordered_site(chain: Chain) -> int:
    """The site of the impurity (the most negative mu), or the centre for a periodic chain."""
    return int(np.argmin(chain.mu)) if np.any(chain.mu != chain.mu[0]) else chain.N // 2


def continuation_sweep(chains: Sequence[Chain], *, model: str = "order2", terms: str = "derived",
                       t_max: float | None = None, backend: str = "fast") -> dict[str, np.ndarray]:
    """Numerical continuation as the paper does it: the first point from rest, each next one
    from the previous point's final state (its basin's neighbour); a point that did not
    converge hands on its state all the same, unless it diverged (then the next starts from rest)."""
    B = len(chains)
    N = chains[0].N
    out = {"status": np.empty(B, np.int8), "A": np.empty((B, N), complex), "u_amplitude": np.empty((B, N)),
           "E_c": np.empty((B, N)), "t_end": np.empty(B), "nfev": np.empty(B, np.int64)}
    A0: Any = "rest"
    for i, c in enumerate(chains):
        r = solve_many([c], model=model, terms=terms, A0=A0, t_max=t_max, backend=backend)
        for k in out:
            out[k][i] = r[k][0]
        ok = r["status"][0] not in (STATUS_CODES["diverged"], STATUS_CODES["failed"])
        A0 = r["A"][0] if ok and np.all(np.isfinite(r["A"][0])) else "rest"
    return out
