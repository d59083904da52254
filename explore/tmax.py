"""Does a shorter integration time (fixed end, convergence required) explain hardening 97.1 % at 1 %?"""
import sys
import numpy as np
sys.path.insert(0, "explore")
from integ import nominal, perturbed, SEED, DELTAS
from duffing_lattice.studies.base import sample_rng
from duffing_lattice.studies.common import REGIMES, solve_many
from duffing_lattice.analysis import readings as R
regime = sys.argv[1] if len(sys.argv) > 1 else "hardening"
nom = nominal(regime)
T = 2 * np.pi / nom.Theta
ref = solve_many([nom, nom.replace(mu=0.0)], t_max=500 * T)
for idl in range(4):
    chains = [perturbed(nom, DELTAS[idl], sample_rng(SEED, REGIMES.index(regime), idl, s)) for s in range(1000)]
    r = solve_many(chains, t_max=500 * T)
    t_conv = np.where(r["status"] == 0, r["t_end"] / T, np.inf)
    fit = R.RULE_SETS["paper-hardening-fit" if regime == "hardening" else "literal"]
    line = []
    for P in (50, 100, 150, 200, 300, 500):
        st = np.where(t_conv <= P, 0, 1)
        ok = R.score(r["A"], st, ref["A"][0], ref["A"][1], 20, fit)
        line.append(f"{P}T: conv {np.mean(t_conv <= P)*100:5.1f} fit {ok.mean()*100:5.1f}")
    print(regime, DELTAS[idl], " | ".join(line), "| t_conv quantiles (periods)", np.round(np.quantile(t_conv[np.isfinite(t_conv)], [0.01, 0.03, 0.5, 0.97, 0.99]), 1), flush=True)
