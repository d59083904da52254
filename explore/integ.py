"""Integrate the robustness samples once per integration reading; store raw end states (npz)."""
from __future__ import annotations
import argparse, time, json
from pathlib import Path
import numpy as np
from duffing_lattice.studies.base import sample_rng
from duffing_lattice.studies.common import REGIMES, regime_chain, solve_many

OUT = Path(__file__).parent / "data"
THETA = {"hardening": 0.336, "softening": 0.312}
DELTAS = [0.01, 0.025, 0.05, 0.10]
SEED = 20261214


def nominal(regime):
    return regime_chain(regime, {}, Theta=THETA[regime])


def perturbed(nom, delta, rng, law="total", params="zkF"):
    from duffing_lattice.analysis.readings import perturb
    names = [n for c, n in zip("zkF", ("zeta", "stiffness", "forcing")) if c in params]
    return perturb(nom, delta, rng.uniform(-1.0, 1.0, (3, nom.N)), law, names)


def _old_perturbed(nom, delta, rng, law="total", params="zkF"):
    N = nom.N
    U_zeta, U_k, U_F = rng.uniform(-1.0, 1.0, (3, N))
    dz = delta if "z" in params else 0.0
    dk = delta if "k" in params else 0.0
    dF = delta if "F" in params else 0.0
    zeta = nom.zeta_eps * (1.0 + dz * U_zeta)
    eps = nom.eps
    if law == "total":          # k_n = k_nom (1 + delta U)
        mu = nom.mu + dk * U_k * (1.0 / eps + nom.mu)
    elif law == "disorder":     # f(n) -> f(n)(1 + delta U): only the impurity moves
        mu = nom.mu * (1.0 + dk * U_k)
    elif law == "disorder_scale":  # f(n) -> f(n) + delta |f_imp| U (absolute on the disorder scale)
        mu = nom.mu + dk * U_k * np.max(np.abs(nom.mu))
    elif law == "omega":        # omega_n = omega_nom (1 + delta U)
        mu = ((1.0 + eps * nom.mu) * (1.0 + dk * U_k) ** 2 - 1.0) / eps
    else:
        raise ValueError(law)
    K = nom.K * (1.0 + dF * U_F)
    return nom.replace(zeta_eps=zeta, mu=mu, K=K)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("name")
    ap.add_argument("--regimes", default="hardening,softening")
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--law", default="total")
    ap.add_argument("--params", default="zkF")
    ap.add_argument("--start", default="rest")  # rest, zero, warm, cont
    ap.add_argument("--terms", default="derived")
    ap.add_argument("--model", default="order2")
    ap.add_argument("--cont_steps", type=int, default=4)
    a = ap.parse_args()
    OUT.mkdir(exist_ok=True)
    res = {}
    t0 = time.time()
    for regime in a.regimes.split(","):
        nom = nominal(regime)
        tmax = 500 * 2 * np.pi / nom.Theta
        model = a.model
        ref = solve_many([nom, nom.replace(mu=0.0)], model="order2" if model == "lattice" else model,
                         terms=a.terms, t_max=tmax)
        res[f"{regime}/ref_A"] = ref["A"][0]
        res[f"{regime}/clean_A"] = ref["A"][1]
        res[f"{regime}/ref_status"] = ref["status"]
        S, N = a.samples, nom.N
        A = np.full((len(DELTAS), S, N), np.nan, complex)
        st = np.full((len(DELTAS), S), -1, np.int8)
        for idl, d in enumerate(DELTAS):
            rngs = [sample_rng(SEED, REGIMES.index(regime), idl, s) for s in range(S)]
            chains = [perturbed(nom, d, r, a.law, a.params) for r in rngs]
            if a.law == "total" and a.params == "zkF":  # the study's own perturbed_chain, same draws
                from duffing_lattice.studies.robustness import perturbed_chain
                alt = [perturbed_chain(nom, d, sample_rng(SEED, REGIMES.index(regime), idl, s)) for s in range(3)]
                assert all(np.array_equal(x.mu, y.mu) and np.array_equal(x.K, y.K) for x, y in zip(alt, chains))
            if model == "lattice":
                from duffing_lattice.solvers.run import simulate  # noqa
                raise SystemExit("use lattice.py")
            if a.start == "cont":
                A0s = [ref["A"][0]] * S
                for j in range(1, a.cont_steps + 1):
                    f = j / a.cont_steps
                    cs = [perturbed(nom, d * f, sample_rng(SEED, REGIMES.index(regime), idl, s), a.law, a.params)
                          for s in range(S)]
                    r = solve_many(cs, model=model, terms=a.terms, t_max=tmax, A0s=A0s)
                    A0s = [x if np.all(np.isfinite(x)) else "rest" for x in r["A"]]
            else:
                A0 = {"rest": "rest", "zero": "zero", "warm": ref["A"][0]}[a.start]
                r = solve_many(chains, model=model, terms=a.terms, t_max=tmax, A0s=[A0] * S)
            A[idl], st[idl] = r["A"], r["status"]
            print(regime, d, "conv", np.mean(r["status"] == 0), f"{time.time()-t0:.1f}s", flush=True)
        res[f"{regime}/A"] = A
        res[f"{regime}/status"] = st
    np.savez_compressed(OUT / f"{a.name}.npz", **res, meta=json.dumps(vars(a)))
    print("done", a.name, f"{time.time()-t0:.1f}s")


if __name__ == "__main__":
    main()
