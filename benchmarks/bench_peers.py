"""Against the peer a user might pick instead: diffrax (JAX, CPU, float64, Dopri8, same tolerances).

Needs ``pip install '.[peers]'``; without jax/diffrax it says so and exits 0.

(a) the order-1 amplitude equation (Eq. "Seculares_1", rotating frame) to t = 4000 over 256
    Monte Carlo chains (1 % uncertainty on zeta, mu, K): diffrax ``jit(vmap(solve))`` (per-sample
    error control, like ours) and the whole batch as one ODE (one shared step size), against
    ``integrate_batch("order1", ...)``;
(b) the lattice (Eq. "Eq mec normalizada") over 500 forcing periods, final state only, 64 chains.
Per sample, one core (``XLA_FLAGS`` single-threaded, ``workers=1``), compile excluded, medians of 3.
The JAX right-hand sides are written for this benchmark and checked against the package's on random
states first.
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import statistics
import sys
import time

import numpy as np

try:
    import diffrax
    import jax
    import jax.numpy as jnp
except ImportError:
    print("## Peers\n\ndiffrax / jax are not installed (pip install '.[peers]'): comparison skipped.")
    sys.exit(0)

jax.config.update("jax_enable_x64", True)

import duffing_lattice as dl  # noqa: E402
from duffing_lattice.equations.amplitude import AmplitudeEquation  # noqa: E402
from duffing_lattice.equations.lattice import Lattice  # noqa: E402
from duffing_lattice.solvers.batched import integrate_batch  # noqa: E402

RTOL, ATOL = 1e-6, 1e-8


def median(fn, repeats=3):
    ts, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def chains(base, B, seed=1):
    rng = np.random.default_rng(seed)
    N = base.N
    return [base.replace(zeta_eps=base.zeta_eps * (1 + 0.01 * rng.uniform(-1, 1, N)),
                         mu=base.mu + 0.01 * rng.uniform(-1, 1, N) * (1 / base.eps + base.mu),
                         K=base.K * (1 + 0.01 * rng.uniform(-1, 1, N))) for _ in range(B)]


def shift_fixed(x, k):
    """(x_{n+k}, x_{n-k}) with zeros outside (fixed ends), last axis = sites."""
    z = jnp.zeros(x.shape[:-1] + (k,))
    return jnp.concatenate([x[..., k:], z], -1), jnp.concatenate([z, x[..., :-k]], -1)


def order1_jax(c):
    eps, s, sigma, chi = c.eps, c.sign, c.sigma, c.chi_l

    def f(t, y, args):
        Lam, mu, zeta = args
        N = Lam.shape[-1]
        a, b = y[..., :N], y[..., N:]
        A = a + 1j * b
        g = s * Lam**3 + 3 * s * (a * a + b * b) * A + (6 * s * Lam**2 + 2j * zeta + mu - 2 * sigma) * A
        for k, ch in enumerate(chi, start=1):
            p, m = shift_fixed(A, k)
            g = g + ch * (2 * A - p - m)
        d = 0.5j * eps * g
        return jnp.concatenate([d.real, d.imag], -1)
    return f


def lattice_jax(c):
    eps, s, Th, chi = c.eps, c.sign, c.Theta, c.chi_l

    def f(t, y, args):
        K, mu, zeta = args
        N = K.shape[-1]
        u, v = y[..., :N], y[..., N:]
        lin = 2 * zeta * v + s * u**3 + mu * u
        for k, ch in enumerate(chi, start=1):
            p, m = shift_fixed(u, k)
            lin = lin + ch * (2 * u - p - m)
        return jnp.concatenate([v, -u - eps * lin - K * jnp.cos(Th * t)], -1)
    return f


def solver(f, t1, batch_as_one):
    term = diffrax.ODETerm(f)

    def solve(y0, args):
        return diffrax.diffeqsolve(term, diffrax.Dopri8(), 0.0, t1, None, y0, args,
                                   stepsize_controller=diffrax.PIDController(rtol=RTOL, atol=ATOL),
                                   saveat=diffrax.SaveAt(t1=True), max_steps=2_000_000).ys[-1]
    if batch_as_one:
        return jax.jit(solve)
    return jax.jit(jax.vmap(solve))


def compare(name, cs, model, f_jax, args_of, t1, y0):
    B = len(cs)
    ref_eq = Lattice(cs[0]) if model == "lattice" else AmplitudeEquation(cs[0], 1)
    y_rand = np.random.default_rng(0).normal(size=(2 * cs[0].N,))
    got = np.asarray(f_jax(0.3, jnp.asarray(y_rand), tuple(jnp.asarray(a[0]) for a in args_of(cs))))
    assert np.allclose(got, ref_eq.rhs(0.3, y_rand), rtol=1e-12, atol=1e-14), "JAX rhs differs from the package's"
    args = tuple(jnp.asarray(a) for a in args_of(cs))
    Y0 = jnp.asarray(y0)
    rows = []
    integrate_batch(model, cs[:2], y0[:2], 10.0, workers=1, terms="paper")      # compile / load cache
    t_ours, r = median(lambda: integrate_batch(model, cs, y0, t1, workers=1, terms="paper"))
    for label, one in (("jit(vmap)", False), ("whole batch as one ODE", True)):
        fn = solver(f_jax, t1, one)
        fn(Y0, args).block_until_ready()                                            # compile
        t, out = median(lambda fn=fn: fn(Y0, args).block_until_ready())
        err = float(np.max(np.abs(np.asarray(out) - r.y)) / np.max(np.abs(r.y)))
        rows.append((label, t, err))
    print(f"\n{name}: {B} samples, per sample on one core (compile excluded, medians of 3)\n")
    print("| method | ms per sample | ours faster by | max rel. difference of final states vs ours |")
    print("|---|---|---|---|")
    print(f"| duffing-lattice fast path (DOP853, per-sample error control) | {1e3 * t_ours / B:.3f} | 1.0x | |")
    for label, t, err in rows:
        print(f"| diffrax Dopri8, {label} | {1e3 * t / B:.3f} | {t / t_ours:.1f}x | {err:.1e} |")


def main() -> None:
    print(f"## Peers: diffrax {diffrax.__version__}, jax {jax.__version__} (CPU, float64)")
    base = dl.preset("paper-hardening")
    cs = chains(base, 256)
    args = lambda cs: (np.stack([c.Lambda for c in cs]), np.stack([c.mu for c in cs]),  # noqa: E731
                       np.stack([c.zeta_eps for c in cs]))
    y0 = np.stack([np.concatenate([-c.Lambda, np.zeros(c.N)]) for c in cs])
    compare("(a) order-1 equation to t = 4000", cs, "order1", order1_jax(base), args, 4000.0, y0)
    cs = chains(base, 64, seed=2)
    args = lambda cs: (np.stack([c.K for c in cs]), np.stack([c.mu for c in cs]),  # noqa: E731
                       np.stack([c.zeta_eps for c in cs]))
    t1 = 500 * 2 * np.pi / base.Theta
    compare("(b) lattice, 500 forcing periods, final state only", cs, "lattice", lattice_jax(base), args, t1,
            np.zeros((64, 2 * base.N)))


if __name__ == "__main__":
    main()
