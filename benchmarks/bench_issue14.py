"""Issue 14 side by side, one run: what goes through the public API per sample (order 1 / order 2
``ensemble`` against scipy ``solve_ivp`` DOP853 with the numpy right-hand side on the same chains),
what batching per-trajectory Theta buys (a Theta sweep of 200 points: one batch against one batch
per Theta, the path before issue 14), the lattice's window observer against the bare integration,
and the mu schedule of the disorder-toggle study against scipy restarted segment by segment.
Each table states the target, the measurement and whether it is met."""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import duffing_lattice as dl
from duffing_lattice.equations.amplitude import make_equation
from duffing_lattice.solvers import backends
from duffing_lattice.solvers.batched import integrate_batch
from duffing_lattice.solvers.steady import SteadyCriterion


def chains_mc(B, seed=0, delta=0.01):
    c = dl.preset("paper-hardening")
    rng = np.random.default_rng(seed)
    return [c.replace(mu=c.mu + delta * rng.standard_normal(c.N), K=c.K * (1 + delta * rng.standard_normal(c.N)))
            for _ in range(B)]


def scipy_ivp_steady(chain, model):
    """solve_ivp(DOP853) with the numpy rhs and the steady-state criterion as a terminal event."""
    eq = make_equation(chain, model)
    crit = SteadyCriterion()

    def event(t, y):
        return 0.0 if crit.met(eq.rhs, t, y, None)[0] else 1.0
    event.terminal = True
    t = time.perf_counter()
    solve_ivp(eq.rhs, (0.0, 500 * 2 * np.pi / chain.Theta), eq.initial_state("rest"), method="DOP853", rtol=1e-6,
              atol=1e-8, events=event)
    return time.perf_counter() - t


def med(fn, repeats=3):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def row(*cells):
    print("| " + " | ".join(str(c) for c in cells) + " |")


def ensemble_table(B=256, n_scipy=6):
    print("## `ensemble` per sample through the public API (N = 41, 1 worker, paper-hardening, 1 % disorder; "
          "medians of 7 runs; post-processing: the median over the runs of each one's share)\n")
    row("model", "scipy solve_ivp DOP853, numpy rhs (median of %d)" % n_scipy, "ensemble per sample",
        "integration per sample", "post-processing", "speed-up", "target", "met")
    row(*["---"] * 8)
    chains = chains_mc(B)
    walls = []
    real = backends.integrate_batch

    def spy(*a, **k):
        r = real(*a, **k)
        walls.append(r.wall_s)
        return r
    for model, target in (("order1", 50), ("order2", None)):
        dl.ensemble(chains[:2], model, workers=1)
        t_sc = statistics.median(scipy_ivp_steady(c, model) for c in chains[:n_scipy])
        backends.integrate_batch = spy
        try:
            per, integ = [], []
            for _ in range(7):
                walls.clear()
                t = time.perf_counter()
                dl.ensemble(chains, model, workers=1)
                per.append((time.perf_counter() - t) / B)
                integ.append(sum(walls) / B)
        finally:
            backends.integrate_batch = real
        p, i = statistics.median(per), statistics.median(integ)
        # each run's post-processing against its own integration: the integration's spread from
        # run to run (a few ms on this shared machine) is as large as the post-processing itself
        over = statistics.median((a - b) / b for a, b in zip(per, integ, strict=True))
        row(model, f"{1e3 * t_sc:.1f} ms", f"{1e3 * p:.2f} ms", f"{1e3 * i:.2f} ms",
            f"+{100 * over:.1f} % (of the medians: +{100 * (p - i) / i:.1f} %)",
            f"x{t_sc / p:.0f}", (f">= x{target}; " if target else "") + "post <= +10 %",
            ("yes" if (target is None or t_sc / p >= target) else "no") + " / " + ("yes" if over <= 0.10 else "no"))
    print()


def sweep_table(n=200):
    print(f"## Theta sweep of {n} points, order 2 from rest (N = 41, 1 worker)\n")
    row("path", "wall (s)", "per point (ms)", "ratio", "same statuses and states (1e-12)")
    row(*["---"] * 5)
    c = dl.preset("paper-hardening")
    chains = [c.replace(Theta=float(t)) for t in np.linspace(0.325, 0.35, n)]
    dl.steady_states(chains[:2])
    t_new = med(lambda: dl.steady_states(chains, workers=1), 1)
    new = dl.steady_states(chains, workers=1)
    t_old = med(lambda: [dl.steady_state(ch) for ch in chains], 1)     # one batch per Theta (before issue 14)
    old = [dl.steady_state(ch) for ch in chains]
    same = all(a.status == b.status and np.max(np.abs(a.A - b.A)) < 1e-12 for a, b in zip(new, old, strict=True))
    row("one batch per Theta (before)", f"{t_old:.2f}", f"{1e3 * t_old / n:.2f}", "1.00", "")
    row("one batch, per-trajectory Theta", f"{t_new:.2f}", f"{1e3 * t_new / n:.2f}", f"x{t_old / t_new:.1f}", same)
    print()


def lattice_table(repeats=9):
    print("## One lattice run, paper protocol (500 periods, window of 300 periods x 1000 samples, max|u| and "
          "the Theta / 3 Theta harmonics)\n")
    row("run", "wall (s)", "ratio to bare", "target", "met")
    row(*["---"] * 5)
    c = dl.preset("paper-hardening")
    T = 2 * np.pi / c.Theta
    dl.simulate(c.replace(N=5, mu=0.0), periods=4, discard=1)
    integrate_batch("lattice", [c], "rest", 10.0, workers=1)
    # alternating pairs: a busy spell of this shared machine slows both runs of a pair alike
    bares, fulls = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        integrate_batch("lattice", [c], "rest", 500 * T, workers=1)
        bares.append(time.perf_counter() - t)
        t = time.perf_counter()
        dl.simulate(c)
        fulls.append(time.perf_counter() - t)
    bare, full = statistics.median(bares), statistics.median(fulls)
    ratio = statistics.median(f / b for f, b in zip(fulls, bares, strict=True))
    row("bare integration (no window)", f"{bare:.3f}", "1.00", "", "")
    row("simulate (window observer, public API)", f"{full:.3f}", f"{ratio:.2f}", "<= 1.2",
        "yes" if ratio <= 1.2 else "no")
    print(f"\n(medians of {repeats} alternating pairs; the ratio is the median of the pairs' ratios)\n")


def toggle_table():
    print("## Disorder toggle (hardening, 230 periods, switched at 30 and 130): mu schedule on the compiled path\n")
    row("path", "wall (s)", "ratio", "max |envelope difference|")
    row(*["---"] * 4)
    from duffing_lattice.studies.disorder_toggle import DisorderToggle
    st = DisorderToggle()
    cfg = st.config({"regimes": ["hardening"]}, quick=True)
    task = st.tasks(cfg)[0]
    st.compute(st.config({"regimes": ["hardening"], "periods": 40, "on_period": 5, "off_period": 20}, quick=True),
               task)
    t_fast = med(lambda: st.compute(cfg, task), 1)
    fast = st.compute(cfg, task)
    st.compiled = False
    t_sc = med(lambda: st.compute(cfg, task), 1)
    ref = st.compute(cfg, task)
    st.compiled = True
    d = float(np.max(np.abs(fast.values["envelope"] - ref.values["envelope"])))
    row("scipy DOP853, three segments (before)", f"{t_sc:.2f}", "1.00", "")
    row("compiled, one run with the schedule", f"{t_fast:.2f}", f"x{t_sc / t_fast:.1f}", f"{d:.1e}")
    print()


def saturation_table():
    print("## Saturation map at the paper's grid (2 regimes x 3 C_l1 x 12 N x 33 Theta = 2376 steady states, "
          "72 tasks, serial, 1 worker)\n")
    row("path", "wall (s)", "per point (ms)", "ratio", "same statuses; max |E_c| difference")
    row(*["---"] * 5)
    from duffing_lattice.studies import common
    from duffing_lattice.studies.saturation import Saturation
    st = Saturation()
    cfg = st.config({})
    tasks = st.tasks(cfg)
    st.compute(st.config({}, quick=True), st.tasks(st.config({}, quick=True))[0])

    def run_all():
        return [st.compute(cfg, t) for t in tasks]
    t0 = time.perf_counter()
    new = run_all()
    t_new = time.perf_counter() - t0
    key = common._batch_key
    common._batch_key = lambda c: (key(c), c.eps, c.Theta)           # the grouping before issue 14
    try:
        t0 = time.perf_counter()
        old = run_all()
        t_old = time.perf_counter() - t0
    finally:
        common._batch_key = key
    same = all(np.array_equal(a.values["status"], b.values["status"]) for a, b in zip(new, old, strict=True))
    dE = max(float(np.nanmax(np.abs(a.values["E_c"] - b.values["E_c"]))) for a, b in zip(new, old, strict=True))
    n = sum(v.values["status"].size for v in new)
    row("one batch per Theta (before)", f"{t_old:.1f}", f"{1e3 * t_old / n:.2f}", "1.00", "")
    row("one batch per task (per-trajectory Theta)", f"{t_new:.1f}", f"{1e3 * t_new / n:.2f}", f"x{t_old / t_new:.1f}",
        f"{same}; {dE:.1e}")
    print()


def main(argv):
    which = set(argv) or {"ensemble", "sweep", "lattice", "toggle", "saturation"}
    print("# Issue 14: per-trajectory parameters, schedules, batched post-processing\n")
    for name, fn in (("ensemble", ensemble_table), ("sweep", sweep_table), ("lattice", lattice_table),
                     ("toggle", toggle_table), ("saturation", saturation_table)):
        if name in which:
            fn()
            sys.stdout.flush()


if __name__ == "__main__":
    main(sys.argv[1:])
