"""Full lattice (Eq. Eq mec normalizada) from rest on a subsample of the same draws; |A_n| = |u_n at 3 Theta| / 2."""
import sys, time, json
import numpy as np
from duffing_lattice.solvers.batched import integrate_batch
from duffing_lattice.studies.base import sample_rng
from duffing_lattice.studies.common import REGIMES, solve_many
sys.path.insert(0, "explore")
from integ import nominal, perturbed, DELTAS, SEED, OUT

S = int(sys.argv[1]) if len(sys.argv) > 1 else 200
spp = int(sys.argv[2]) if len(sys.argv) > 2 else 40
name = sys.argv[3] if len(sys.argv) > 3 else "lattice"
res = {}
t0 = time.time()
for regime in ("hardening", "softening"):
    nom = nominal(regime)
    T = 2 * np.pi / nom.Theta
    t_end, t_start = 500 * T, 200 * T
    M = 300 * spp
    def run(chains):
        r = integrate_batch("lattice", chains, "rest", t_end, window=(t_start, T / spp, M), harmonics=(1, 3),
                            t_record=t_end - T)
        A = r.harmonic(3) / 2.0
        st = np.where(r.status == 0, np.where(r.periodicity_residual < 1e-3, 0, 2), 4).astype(np.int8)
        return A, st, r.periodicity_residual
    Aref, stref, _ = run([nom, nom.replace(mu=0.0)])
    res[f"{regime}/ref_A"], res[f"{regime}/clean_A"], res[f"{regime}/ref_status"] = Aref[0], Aref[1], stref
    A = np.full((4, S, nom.N), np.nan, complex); st = np.full((4, S), -1, np.int8); pr = np.full((4, S), np.nan)
    for idl, d in enumerate(DELTAS):
        chains = [perturbed(nom, d, sample_rng(SEED, REGIMES.index(regime), idl, s)) for s in range(S)]
        A[idl], st[idl], pr[idl] = run(chains)
        print(regime, d, "periodic-steady", np.mean(st[idl] == 0), "median resid", np.nanmedian(pr[idl]), f"{time.time()-t0:.0f}s", flush=True)
    res[f"{regime}/A"], res[f"{regime}/status"], res[f"{regime}/resid"] = A, st, pr
np.savez_compressed(OUT / f"{name}.npz", **res, meta=json.dumps(dict(S=S, spp=spp)))
print("done", time.time() - t0)
