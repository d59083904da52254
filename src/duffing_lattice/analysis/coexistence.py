"""Coexisting steady states against Theta: deflated Newton seeded by time integration.

At each Theta, ``n_random`` random initial amplitudes are integrated to their steady state
(Eq. "critério de regime permanente", the compiled integrator of ``solvers.batched``); the
converged end states seed the deflated Newton of ``solvers.deflation`` (with the lattice at rest
and random starts), which also finds the unstable states. Each state is classified as localized
with the paper's soliton rule (``analysis.localization.classify_soliton``: one dominant peak, the
second at most half of it), a peak at the disordered site and max / median of |A_n| of at least
:data:`LOCALIZATION_MIN`.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..defaults import PERIODS
from ..params import Chain
from ..status import CONVERGED
from ..solvers.batched import integrate_batch
from ..solvers.deflation import coexisting_states
from ..solvers.newton import newton_steady
from .localization import SolitonRule, classify_soliton, localization_ratio

__all__ = ["LOCALIZATION_MIN", "is_localized", "coexistence_scan"]


LOCALIZATION_MIN = 5.0   # max / median of |A_n| of a localized state (the low, non-resonant one has ~2)


_RULE = SolitonRule()


def is_localized(A: np.ndarray, site: int, rule: SolitonRule = _RULE,
                 min_ratio: float = LOCALIZATION_MIN) -> bool:
    """One dominant peak of |A_n| (second peak <= max_ratio of it, the paper's rule) at the
    disordered site, standing ``min_ratio`` times above the median of the profile."""
    a = np.abs(np.asarray(A))
    cl = classify_soliton(a, True, float(np.max(a)), rule)
    return bool(cl.soliton and int(np.argmax(a)) == site and localization_ratio(a) >= min_ratio)


def coexistence_scan(chain: Chain, Thetas: Sequence[float], *, model: str = "order2", n_random: int = 16,
                     scale: float = 1.0, seed: int = 0, n_deflation_random: int = 8,
                     max_attempts: int = 60, branch: Any = None) -> dict[str, Any]:
    """Steady states, stable states and stable localized states at each Theta.

    ``branch`` (a ``continuation`` Branch in Theta with ``save_states``) adds its states where it
    crosses each Theta to the starts, so the unstable states of the branch are found too.

    Returns
    -------
    dict of arrays (one entry per Theta): ``Theta``, ``n_states``, ``n_stable``,
    ``n_stable_localized``, ``n_time_domain`` (distinct converged end states of the time
    integrations), ``time_domain_matched`` (how many of those Newton / deflation found),
    ``n_time_domain_converged``; and ``states`` (list of the CoexistingStates).
    """
    rng = np.random.default_rng(seed)
    site = chain.disordered_site
    rows: dict[str, list[Any]] = {k: [] for k in ("Theta", "n_states", "n_stable", "n_stable_localized",
                                                 "n_time_domain", "time_domain_matched", "n_time_domain_converged",
                                                 "states")}
    for Th in Thetas:
        c = chain.replace(Theta=float(Th))
        N = c.N
        rest = -c.Lambda.astype(complex)
        A0 = rest[None, :] + scale * (rng.normal(size=(n_random, N)) + 1j * rng.normal(size=(n_random, N)))
        T = 2.0 * np.pi / float(Th)
        br = integrate_batch(model, [c] * n_random, A0, PERIODS * T, steady=True, workers=1)
        ends: list[np.ndarray] = []
        for b in np.flatnonzero(np.asarray(br.status) == CONVERGED):
            y = np.asarray(br.y[b])
            r = newton_steady(c, model, A0=y[:N] + 1j * y[N:], tol=1e-11)
            if r.converged and not any(np.max(np.abs(r.A - e)) < 1e-7 for e in ends):
                ends.append(r.A)
        extra: list[np.ndarray] = []
        if branch is not None and branch.states is not None:
            p = np.asarray(branch.p)
            cross = np.flatnonzero((p[:-1] - Th) * (p[1:] - Th) <= 0.0)
            extra = [branch.states[i] for i in cross]
        cs = coexisting_states(c, model, starts=ends + extra + [rest], n_random=n_deflation_random, seed=seed,
                               scale=scale, max_attempts=max_attempts)
        loc = np.array([is_localized(a, site) for a in cs.A], dtype=bool)
        rows["Theta"].append(float(Th))
        rows["n_states"].append(len(cs))
        rows["n_stable"].append(int(np.sum(cs.stable)))
        rows["n_stable_localized"].append(int(np.sum(cs.stable & loc)) if len(cs) else 0)
        rows["n_time_domain"].append(len(ends))
        rows["time_domain_matched"].append(int(sum(cs.match(e) >= 0 for e in ends)))
        rows["n_time_domain_converged"].append(int(np.sum(np.asarray(br.status) == CONVERGED)))
        rows["states"].append(cs)
    out: dict[str, Any] = {k: np.array(v) for k, v in rows.items() if k != "states"}
    out["states"] = rows["states"]
    return out
