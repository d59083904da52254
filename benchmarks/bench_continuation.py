"""Steady states without time stepping: Newton continuation vs the paper's time-domain sweep.

The order-2 amplitude equation (Eq. "soliton") of ``preset("paper-hardening")`` (N = 41), on a
uniform grid of ``--points`` Theta values in [--start, --stop] (default 200 points in
[0.330, 0.341], the stable part of the branch below its first fold at Theta ~ 0.34113):

(a) ``continuation(..., method="natural")`` with a fixed step (one Newton solve per grid point,
    tangent predictor, analytic banded Jacobian), eigenvalues and observables included;
(b) the time-domain sweep the paper uses for numerical continuation: at each grid point
    ``steady_state`` (DOP853, rtol 1e-6, atol 1e-8, Eq. "critério de regime permanente") started
    from the previous point's steady state;
(c) for information, ``continuation(..., method="arclength")`` over [--start, --arc-stop] (adaptive
    step, through the folds, with fold / Hopf / branch-point detection).

Both (a) and (b) start from the same state: the time-domain steady state from rest at the first
grid point (not timed). ``--subset K`` times the time-domain sweep on the first K grid points only
and extrapolates linearly to the whole grid (said so in the output).

Prints the timings, the ratio (b)/(a) and the largest differences between the two on the part of
the grid where the branch is stable and the time integration converged.

Usage::

    python benchmarks/bench_continuation.py [--points 200] [--subset K] [--quick]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from duffing_lattice import preset, steady_state
from duffing_lattice.solvers.continuation import continuation


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200)
    ap.add_argument("--start", type=float, default=0.330)
    ap.add_argument("--stop", type=float, default=0.341)
    ap.add_argument("--arc-stop", type=float, default=0.345)
    ap.add_argument("--subset", type=int, default=None, help="time-domain points to run (extrapolate)")
    ap.add_argument("--quick", action="store_true", help="20 points, time-domain subset of 10")
    args = ap.parse_args(argv)
    if args.quick:
        args.points, args.subset = 20, 10
    chain = preset("paper-hardening")
    grid = np.linspace(args.start, args.stop, args.points)
    h = grid[1] - grid[0]
    print(f"# bench_continuation: N = {chain.N}, order 2, {args.points} Theta points in "
          f"[{args.start}, {args.stop}] (step {h:.3g}); {platform.processor() or platform.machine()}, "
          f"python {platform.python_version()}")

    s0 = steady_state(chain.replace(Theta=float(grid[0])), "order2")
    assert s0.converged, s0.status

    # (a) Newton continuation on the grid ---------------------------------------------------------
    t = time.perf_counter()
    br = continuation(chain, "Theta", float(grid[0]), float(grid[-1]), method="natural", ds=h, ds_min=h,
                      ds_max=h, A0=s0.A, max_points=args.points + 5, save_states=True)
    t_newton = time.perf_counter() - t
    assert br.status == "completed" and len(br) == args.points, (br.status, br.message, len(br))
    np.testing.assert_allclose(br.p, grid, rtol=0, atol=1e-12)

    # (b) the time-domain sweep, on the scipy path (the paper's tool) and on the compiled path ---
    K = args.points if args.subset is None else max(2, min(args.subset, args.points))
    sweeps = {}
    for backend in ("scipy", "fast"):
        A_prev = s0.A
        A_td, status, nfev = [s0.A], [s0.status], []
        t = time.perf_counter()
        for th in grid[1:K]:
            s = steady_state(chain.replace(Theta=float(th)), "order2", A0=A_prev, backend=backend)
            A_td.append(s.A)
            status.append(s.status)
            nfev.append(s.nfev)
            A_prev = s.A
        t_run = time.perf_counter() - t
        sweeps[backend] = (t_run * (args.points - 1) / (K - 1), t_run, A_td, status, nfev)
    t_td, t_td_run, A_td, status, nfev = sweeps["scipy"]
    t_fast = sweeps["fast"][0]

    # (c) arclength through the folds, for information --------------------------------------------
    t = time.perf_counter()
    arc = continuation(chain, "Theta", float(grid[0]), args.arc_stop, A0=s0.A, ds=1e-2, max_points=2000)
    t_arc = time.perf_counter() - t

    # differences on the stable, converged part ---------------------------------------------------
    A_td = np.array(A_td)
    ok = np.array([st == "converged" for st in status]) & br.stable[:K]
    dA = np.max(np.abs(br.states[:K][ok] - A_td[ok]), axis=1)
    site = br.site
    # u amplitude at the disordered site from the time-domain states
    from duffing_lattice.equations import reconstruct as rc
    du = []
    for i in np.flatnonzero(ok):
        c = chain.replace(Theta=float(grid[i]))
        co = rc.harmonics(A_td[i], c, order=1)
        du.append(abs(rc.amplitude({k: v[site:site + 1] for k, v in co.items()}, c.Theta)[0] - br.u_amplitude[i]))

    print()
    print("| method | points | wall (s) | per point (ms) | notes |")
    print("|---|---|---|---|---|")
    print(f"| Newton continuation (natural, fixed step) | {len(br)} | {t_newton:.3f} | {1e3 * t_newton / len(br):.2f} "
          f"| mean {np.mean(br.iterations[1:]):.2f} Newton iterations, eigenvalues + observables per point |")
    extra = "" if K == args.points else f" (ran {K - 1} points in {t_td_run:.2f} s, extrapolated)"
    print(f"| time-domain sweep, compiled path (backend fast) | {args.points - 1} | {t_fast:.3f} | "
          f"{1e3 * t_fast / (args.points - 1):.1f} | same steps as scipy |")
    print(f"| time-domain sweep, scipy path (steady_state from the previous point) | {args.points - 1} | {t_td:.3f} | "
          f"{1e3 * t_td / (args.points - 1):.1f} | mean nfev {np.mean(nfev):.0f}; statuses "
          f"{ {str(k): int(v) for k, v in zip(*np.unique(status[1:], return_counts=True), strict=True)} }{extra} |")
    print(f"| pseudo-arclength to Theta = {args.arc_stop} (through folds) | {len(arc)} | {t_arc:.3f} | "
          f"{1e3 * t_arc / len(arc):.2f} | {arc.status}, p in [{arc.p.min():.5f}, {arc.p.max():.5f}], "
          f"{len(arc.folds)} folds, {len(arc.hopfs)} Hopf, "
          f"{sum(s.kind == 'bp' for s in arc.special_points)} branch points |")
    print()
    print(f"ratio time-domain (scipy path) / Newton (per point): {(t_td / (args.points - 1)) / (t_newton / len(br)):.1f}x; "
          f"time-domain (compiled path) / Newton: {(t_fast / (args.points - 1)) / (t_newton / len(br)):.1f}x")
    print(f"stable & converged points compared: {int(ok.sum())} of {K}")
    print(f"largest max_n |A_newton - A_time| = {dA.max():.3g} (median {np.median(dA):.3g}); "
          f"largest |u_amplitude difference| at site {site} = {max(du):.3g}")
    print("(the time-domain state meets max|dA/dt| < 1e-7 with an error ~ 1e-5 in A; Newton's residual "
          f"max|G| <= {br.residual.max():.2g})")
    for f in arc.special_points:
        print(f"  {f.kind:5s} Theta = {f.param:.12f}  interval [{f.interval[0]:.12f}, {f.interval[1]:.12f}]")


if __name__ == "__main__":
    main()
