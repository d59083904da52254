"""Fast path vs the reference path: same machine, same run, same tolerances (rtol 1e-6, atol 1e-8).

(a) one lattice run of ``preset("paper-hardening")`` (N = 41) over 500 forcing periods from rest:
    scipy ``solve_ivp`` DOP853 and LSODA with the numpy right-hand side vs
    ``integrate_batch("lattice", ...)`` (one trajectory, and per trajectory in a batch);
(b) the order-2 amplitude equation (Eq. "soliton") from A0 = -Lambda ("rest") to the steady-state
    criterion (Eq. "critério de regime permanente"), a Monte Carlo set of chains with 1 %
    uncertainty (Eq. "incertezas"): scipy DOP853 stepped with the same stop test vs the fast path,
    per sample;
(c) compile time of the fast path in a fresh process with an empty numba cache vs a second
    process that loads the cache.

Prints a table of medians over repeats. Writes nothing, unless ``--append`` (then appends the
table to benchmarks/results.md).

Usage::

    python benchmarks/bench_fast.py [--repeats 3] [--samples 128] [--scipy-samples 16] [--terms derived]
                                    [--quick] [--append]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import DOP853, solve_ivp

from duffing_lattice import preset
from duffing_lattice.equations.amplitude import make_equation
from duffing_lattice.solvers.batched import integrate_batch
from duffing_lattice.solvers.steady import SteadyCriterion

RTOL, ATOL = 1e-6, 1e-8
HERE = Path(__file__).resolve().parent


def median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def bench_lattice(repeats, periods):
    c = preset("paper-hardening")
    eq = make_equation(c, "lattice")
    t_end = periods * 2 * np.pi / c.Theta
    y0 = np.zeros(2 * c.N)
    rows = []
    integrate_batch("lattice", [c], "rest", 1.0, workers=1)      # load / compile outside the timing
    t_dop, s = median_time(lambda: solve_ivp(eq.rhs, (0, t_end), y0, method="DOP853", rtol=RTOL, atol=ATOL),
                           repeats)
    t_lsoda, sl = median_time(lambda: solve_ivp(eq.rhs, (0, t_end), y0, method="LSODA", rtol=RTOL, atol=ATOL),
                              repeats)
    t_fast, r = median_time(lambda: integrate_batch("lattice", [c], "rest", t_end, workers=1), repeats)
    dev = np.max(np.abs(r.y[0] - s.y[:, -1])) / np.max(np.abs(s.y[:, -1]))
    rows.append((f"(a) lattice N=41, {periods:g} periods", "scipy DOP853 (numpy rhs)", t_dop, s.nfev, ""))
    rows.append(("", "scipy LSODA (numpy rhs)", t_lsoda, sl.nfev, ""))
    # How sensitive is this run to rounding? scipy itself from y0 perturbed by 1e-15.
    y0p = y0.copy()
    y0p[c.N:] = 1e-15 * np.random.default_rng(0).normal(size=c.N)
    sp = solve_ivp(eq.rhs, (0, t_end), y0p, method="DOP853", rtol=RTOL, atol=ATOL)
    dev_p = np.max(np.abs(sp.y[:, -1] - s.y[:, -1])) / np.max(np.abs(s.y[:, -1]))
    rows.append(("", "fast, 1 trajectory", t_fast, int(r.nfev[0]),
                 f"x{t_dop / t_fast:.1f} vs DOP853, x{t_lsoda / t_fast:.1f} vs LSODA; "
                 f"vs scipy DOP853: nfev {int(r.nfev[0]) - s.nfev:+d}, |dy|/|y| = {dev:.1e} "
                 f"(scipy from y0 + 1e-15: nfev {sp.nfev - s.nfev:+d}, |dy|/|y| = {dev_p:.1e})"))
    B = 64
    t_b1, rb = median_time(lambda: integrate_batch("lattice", [c] * B, "rest", t_end, workers=1), repeats)
    t_b2, _ = median_time(lambda: integrate_batch("lattice", [c] * B, "rest", t_end, workers=2), repeats)
    rows.append(("", f"fast, batch of {B}, 1 worker (per traj.)", t_b1 / B, int(rb.nfev[0]),
                 f"x{t_dop / (t_b1 / B):.1f} vs DOP853"))
    rows.append(("", f"fast, batch of {B}, 2 workers (per traj.)", t_b2 / B, int(rb.nfev[0]),
                 f"x{t_dop / (t_b2 / B):.1f} vs DOP853"))
    return rows


def mc_chains(B, delta=0.01, seed=0):
    """Eq. "incertezas": rho(n) = rho_nominal (1 + delta U(n)) on damping, forcing and the
    natural frequency (through the disorder mu: the linear stiffness 1 + eps mu varies by delta)."""
    c = preset("paper-hardening")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(B):
        U = rng.uniform(-1, 1, (3, c.N))
        out.append(c.replace(zeta_eps=c.zeta_eps * (1 + delta * U[0]), K=c.K * (1 + delta * U[1]),
                             mu=c.mu + delta * U[2] * (1 + c.eps * c.mu) / c.eps))
    return out


def scipy_steady(eq, y0, t_end):
    """scipy DOP853 stepped by hand, stopped by the reference path's SteadyCriterion."""
    crit = SteadyCriterion()
    solver = DOP853(eq.rhs, 0.0, y0, t_end, rtol=RTOL, atol=ATOL)
    while solver.status == "running":
        solver.step()
        if crit.met(eq.rhs, solver.t, solver.y, solver.f)[0]:
            return solver.t, solver.y, "converged"
    return solver.t, solver.y, solver.status


def bench_order2(repeats, B, n_scipy, terms):
    chains = mc_chains(B)
    t_end = 1e6
    integrate_batch("order2", chains[:2], "rest", 1.0, workers=1, terms=terms)   # the lane kernel, outside the timing
    per = []
    res = []
    for c in chains[:n_scipy]:
        eq = make_equation(c, "order2", terms)
        y0 = eq.initial_state("rest")
        t, out = median_time(lambda eq=eq, y0=y0: scipy_steady(eq, y0, t_end), 1)
        per.append(t)
        res.append(out)
    t_sc = statistics.median(per)
    t1, r = median_time(lambda: integrate_batch("order2", chains, "rest", t_end, steady=True, workers=1,
                                                terms=terms), repeats)
    t2, _ = median_time(lambda: integrate_batch("order2", chains, "rest", t_end, steady=True, workers=2,
                                                terms=terms), repeats)
    dev = max(np.max(np.abs(r.y[i] - res[i][1])) / np.max(np.abs(res[i][1])) for i in range(n_scipy))
    same = all(r.status_names[i] == res[i][2] for i in range(n_scipy))
    conv = int(np.sum(r.status == 0))
    rows = [(f"(b) order 2 ({terms} terms), N=41, rest -> steady, {B} MC samples (delta 1 %)",
             f"scipy DOP853 (numpy rhs), median of {n_scipy} samples", t_sc, "", ""),
            ("", "fast, 1 worker (per sample)", t1 / B, int(np.median(r.nfev)),
             f"x{t_sc / (t1 / B):.0f}; {conv}/{B} converged; same status: {same}; max |dA|/|A| = {dev:.1e}"),
            ("", "fast, 2 workers (per sample)", t2 / B, int(np.median(r.nfev)), f"x{t_sc / (t2 / B):.0f}")]
    return rows


COMPILE_SNIPPET = r"""
import time
t = time.perf_counter()
import numpy as np
from duffing_lattice import preset
from duffing_lattice.solvers.batched import integrate_batch
from duffing_lattice.solvers.steady import SteadyCriterion
t_imp = time.perf_counter() - t
c = preset("paper-hardening").replace(N=5, mu=0.0)
t = time.perf_counter()
integrate_batch("lattice", [c], "rest", 1.0, workers=1)
integrate_batch("order2", [c], "rest", 1.0, steady=True, workers=1, terms="paper")
integrate_batch("order2", [c], "rest", 1.0, steady=True, workers=1, terms="derived")
print(t_imp, time.perf_counter() - t)
"""


def bench_compile(repeats):
    cold, warm = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            env = dict(os.environ, NUMBA_CACHE_DIR=d)
            for store in (cold, warm):
                out = subprocess.run([sys.executable, "-c", COMPILE_SNIPPET], env=env, check=True,
                                     capture_output=True, text=True).stdout.split()
                store.append((float(out[0]), float(out[1])))
    c_imp, c_run = statistics.median(x[0] for x in cold), statistics.median(x[1] for x in cold)
    w_imp, w_run = statistics.median(x[0] for x in warm), statistics.median(x[1] for x in warm)
    return [("(c) first call (lattice + order 2, tiny run)", "fresh process, empty numba cache", c_run, "",
             f"import {c_imp:.2f} s"),
            ("", "second process, cache on disk", w_run, "", f"import {w_imp:.2f} s; x{c_run / w_run:.0f}")]


def table(rows):
    head = "| case | method | time (s, median) | nfev | notes |\n|---|---|---|---|---|\n"
    return head + "".join(f"| {a} | {b} | {t:.4g} | {n} | {note} |\n" for a, b, t, n, note in rows)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--samples", type=int, default=128, help="Monte Carlo samples for (b), 64-256")
    p.add_argument("--scipy-samples", type=int, default=16, help="of which run with scipy as well")
    p.add_argument("--periods", type=float, default=500.0)
    p.add_argument("--terms", default="derived", choices=("derived", "paper"), help="order-2 coefficients for (b)")
    p.add_argument("--quick", action="store_true", help="50 periods, 32 samples, 1 repeat (smoke test)")
    p.add_argument("--append", action="store_true", help="append the table to benchmarks/results.md")
    a = p.parse_args(argv)
    if a.quick:
        a.repeats, a.samples, a.scipy_samples, a.periods = 1, 32, 4, 50.0
    rows = bench_lattice(a.repeats, a.periods) + bench_order2(a.repeats, a.samples, a.scipy_samples, a.terms)
    rows += bench_compile(a.repeats)
    text = table(rows)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    when = time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())
    hdr = (f"\n## bench_fast ({when}; {platform.processor() or platform.machine()}, "
           f"{os.cpu_count()} cores, load average {load:.1f} at the end; rtol {RTOL}, atol {ATOL}; "
           f"medians of {a.repeats})\n\n")
    print(hdr + text)
    if a.append:
        with open(HERE / "results.md", "a") as fh:
            fh.write(hdr + text)


if __name__ == "__main__":
    main()
