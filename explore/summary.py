import pickle, sys
import numpy as np
from duffing_lattice.analysis import readings as R
sc = pickle.load(open(sys.argv[1] if len(sys.argv) > 1 else "explore/data/scored.pkl", "rb"))
def fmt(s, regs=("hardening", "softening")):
    return "  ".join("/".join(f"{s.rates[r][d]:5.1f}" for d in (0.01, 0.025, 0.05, 0.1)) for r in regs if r in s.rates)
setups = sorted({s.setup for s in sc}, key=[s.setup for s in sc].index)
print("paper                 ", "/".join(f"{v:5.1f}" for v in R.PAPER_ACCEPTANCE["hardening"].values()), " ", "/".join(f"{v:5.1f}" for v in R.PAPER_ACCEPTANCE["softening"].values()))
for st in setups:
    ss = [s for s in sc if s.setup == st]
    lit = [s for s in ss if s.reading == R.Reading()][0]
    print(f"{st:22s} literal {fmt(lit)}   RMS {lit.distance:5.1f} h {lit.distance_regime['hardening']:5.1f} s {lit.distance_regime['softening']:5.1f}")
    for key in ("hardening", "softening", None):
        b = R.distance_table(ss, key)[0]
        print(f"{'':22s} best-{(key or 'joint')[:4]} {fmt(b)}   RMS {b.distance:5.1f} h {b.distance_regime['hardening']:5.1f} s {b.distance_regime['softening']:5.1f}  {b.reading.label()}")
