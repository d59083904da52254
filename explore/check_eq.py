import numpy as np, itertools
from duffing_lattice.analysis.localization import SolitonRule, classify_soliton
from duffing_lattice.analysis.readings import Reading, score
d = np.load("explore/data/base.npz")
rng = np.random.default_rng(1)
for regime in ["hardening", "softening"]:
    ref, free = d[f"{regime}/ref_A"], d[f"{regime}/clean_A"]
    REF = np.abs(ref).max()
    for idl in range(4):
        A, st = d[f"{regime}/A"][idl], d[f"{regime}/status"][idl]
        for ends, sub, prom in itertools.product([False, True], [False, True], [0, 0.01, 0.05, 0.1]):
            r = SolitonRule(ends_are_peaks=ends, subtract_reference=sub, prominence=prom)
            old = np.array([classify_soliton(np.abs(a), s == 0, REF, r, reference=np.abs(free)).soliton for a, s in zip(A, st)])
            new = score(A, st, ref, free, 20, Reading(ends_are_peaks=ends, peak_profile="excess" if sub else "absolute", prominence=prom))
            if (old != new).any(): print("MISMATCH", regime, idl, ends, sub, prom, (old != new).sum())
        print(regime, idl, "literal rate", score(A, st, ref, free, 20).mean())
# random profiles incl. plateaus
X = rng.integers(0, 5, (2000, 12)).astype(float)
X2 = rng.random((2000, 12))
for P in (X, X2):
    for ends, prom in itertools.product([False, True], [0, 0.1, 0.5]):
        refp = np.ones(12)*P.max()
        old = np.array([classify_soliton(p, True, P.max(), SolitonRule(ends_are_peaks=ends, prominence=prom, band=(0,1e9))).soliton for p in P])
        new = score(P, np.zeros(len(P), int), refp, np.zeros(12), 3, Reading(ends_are_peaks=ends, prominence=prom, band=(0,1e9)))
        print("random", ends, prom, (old != new).sum(), old.mean())
