"""Issue 14, point 6: the steady-state shortcut, measured (it is not offered: see the verdict).

Hybrid: integrate to a loose criterion (the transient has decayed: max|dA/dt| < 1e-4,
max|d2A/dt2| < 1e-4), Newton-polish to G(A) = 0 (``newton_steady``) and keep the state only if
Newton converged and every eigenvalue has a negative real part. Reference: the paper's criterion
(1e-7 / 1e-8, ``steady_states``). Compared on robustness samples (order 2, both regimes,
delta 1 % and 5 %) and a Theta sweep from rest: time per sample (1 worker, side by side in this
run), status disagreements, and states that differ by more than 1e-6 (max_n |A_n - A_ref,n|).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import duffing_lattice as dl
from duffing_lattice.solvers.newton import eigenvalues
from duffing_lattice.solvers.steady import SteadyCriterion
from duffing_lattice.status import Status
from duffing_lattice.studies.robustness import perturbed_chain

LOOSE = SteadyCriterion(tol_d1=1e-4, tol_d2=1e-4)
TOL_STATE = 1e-6


def cases(n: int):
    out = []
    for name in ("paper-hardening", "paper-softening"):
        nominal = dl.preset(name)
        for delta in (0.01, 0.05):
            rng = np.random.default_rng(7)
            out.append((f"{name.split('-')[1]}, delta {100 * delta:g} %",
                        [perturbed_chain(nominal, delta, np.random.default_rng(rng.integers(2**63))) for _ in range(n)]))
    c = dl.preset("paper-hardening")
    out.append(("hardening Theta sweep 0.325-0.35 from rest", [c.replace(Theta=float(t)) for t in np.linspace(0.325, 0.35, n)]))
    return out


def hybrid(chains):
    loose = dl.steady_states(chains, criterion=LOOSE, workers=1)
    out = []
    for c, s in zip(chains, loose, strict=True):
        if s.status != Status.CONVERGED:
            out.append((s.status, s.A))
            continue
        n = dl.newton_steady(c, A0=s.A)
        ok = n.status == Status.CONVERGED and float(np.max(eigenvalues(c, n.A).real)) < 0.0
        out.append((Status.CONVERGED if ok else Status.NOT_CONVERGED, n.A))
    return out


def main(n: int = 128) -> None:
    print("## Steady-state shortcut: loose criterion + Newton polish vs the paper's criterion "
          f"(order 2, N = 41, {n} samples per case, 1 worker)\n")
    print("| case | criterion per sample (ms) | hybrid per sample (ms) | speed-up | status disagreements | "
          f"states > {TOL_STATE:g} apart | max state difference |")
    print("|---|---|---|---|---|---|---|")
    dl.steady_states(cases(2)[0][1], workers=1)
    total_bad = 0
    for name, chains in cases(n):
        t_ref, t_hyb = [], []
        for _ in range(3):
            t = time.perf_counter()
            ref = dl.steady_states(chains, workers=1)
            t_ref.append(time.perf_counter() - t)
            t = time.perf_counter()
            hyb = hybrid(chains)
            t_hyb.append(time.perf_counter() - t)
        a, b = statistics.median(t_ref) / n, statistics.median(t_hyb) / n
        status_bad = sum((r.status == Status.CONVERGED) != (h[0] == Status.CONVERGED) for r, h in zip(ref, hyb, strict=True))
        both = [(r.A, h[1]) for r, h in zip(ref, hyb, strict=True) if r.status == Status.CONVERGED and h[0] == Status.CONVERGED]
        diffs = [float(np.max(np.abs(x - y))) for x, y in both]
        far = sum(d > TOL_STATE for d in diffs)
        total_bad += status_bad + far
        print(f"| {name} | {1e3 * a:.2f} | {1e3 * b:.2f} | x{a / b:.2f} | {status_bad} | {far} of {len(both)} | "
              f"{max(diffs, default=float('nan')):.1e} |")
    verdict = "exact" if total_bad == 0 else "not exact"
    print(f"\nVerdict: {verdict} ({total_bad} disagreements); the shortcut is offered only if exact, so it is "
          f"{'offered' if total_bad == 0 else 'not offered'}. (The criterion's own state is a time-domain "
          "state that meets max|dA/dt| < 1e-7, about 1e-5 from the fixed point Newton finds: see bench_continuation.)")


if __name__ == "__main__":
    main()
