import sys, json, glob, time
from pathlib import Path
import numpy as np
from duffing_lattice.analysis import readings as R

DELTAS = [0.01, 0.025, 0.05, 0.10]
def load(path):
    d = np.load(path)
    out = {}
    for reg in ("hardening", "softening"):
        if f"{reg}/A" not in d: continue
        out[reg] = dict(A=d[f"{reg}/A"], status=d[f"{reg}/status"], reference=d[f"{reg}/ref_A"],
                        impurity_free=d[f"{reg}/clean_A"], impurity_site=20, deltas=DELTAS[:d[f"{reg}/A"].shape[0]])
    return out

bands = [(0.25, 4.0)] + ([(0.5, 2.0), (0.75, 1.0 / 0.75)] if "--bands" in sys.argv else [])
readings = [r for b in bands for r in R.enumerate_readings(band=b)]
files = [a for a in sys.argv[1:] if not a.startswith("--")] or sorted(glob.glob("explore/data/*.npz"))
allscored = []
t0 = time.time()
for f in files:
    name = Path(f).stem
    if name == "test": continue
    data = load(f)
    sc = R.score_store(data, readings, setup=name, names={R.RULE_SETS["literal"]: "literal"} if name == "base" else None)
    allscored += sc
    lit = [s for s in sc if s.reading == R.RULE_SETS["literal"]][0]
    best = R.distance_table(sc)[0]
    print(f"{name:24s} literal {lit.distance:5.1f} (h {lit.distance_regime.get('hardening',np.nan):5.1f} s {lit.distance_regime.get('softening',np.nan):5.1f})"
          f" best {best.distance:5.1f} {best.reading.label()}", flush=True)
print(f"scored {len(allscored)} in {time.time()-t0:.0f}s")
import pickle; pickle.dump(allscored, open("explore/data/scored.pkl", "wb"))
for key in (None, "hardening", "softening"):
    print("\n### sorted by", key or "joint")
    rows = R.table_rows(allscored, top=10, key=key)
    print(R.markdown(rows))
out = Path("explore/out"); out.mkdir(exist_ok=True)
(out / "readings.csv").write_text(R.csv_text(R.table_rows(allscored, top=None)))
md = []
for key in (None, "hardening", "softening"):
    md.append(f"## Sorted by RMS distance ({key or 'joint'})\n\n" + R.markdown(R.table_rows(allscored, top=10, key=key)) + "\n")
(out / "readings.md").write_text("\n".join(md))
print("wrote", out)
