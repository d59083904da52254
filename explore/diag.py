import sys
import numpy as np
from duffing_lattice.analysis.readings import Reading, score, local_maxima
names = sys.argv[1:] or ["base"]
for nm in names:
    d = np.load(f"explore/data/{nm}.npz")
    print("=====", nm)
    for reg in ("hardening", "softening"):
        if f"{reg}/A" not in d: continue
        ref, free = np.abs(d[f"{reg}/ref_A"]), np.abs(d[f"{reg}/clean_A"])
        REF = ref.max()
        if nm == names[0]:
            print(reg, "REF nominal %.4f at %d; impurity-free max %.4f at %d, centre %.4f; nominal |A| at 19,21: %.4f; ref status" % (
                REF, ref.argmax(), free.max(), free.argmax(), free[20], ref[19]), d[f"{reg}/ref_status"])
            print("  nominal profile:", np.round(ref[14:27], 3))
            print("  free profile   :", np.round(free[:6], 3), np.round(free[18:23], 3))
        for i, dl in enumerate([0.01, 0.025, 0.05, 0.1]):
            A, st = np.abs(d[f"{reg}/A"][i]), d[f"{reg}/status"][i]
            fin = np.all(np.isfinite(A), 1)
            A0 = np.where(fin[:, None], A, 0)
            mx = A0.max(1); imp = A0[:, 20]
            conv = st == 0
            low = mx < 0.25 * REF; high = mx > 4 * REF
            mask, _ = local_maxima(A0)
            vals = np.where(mask, A0, -np.inf); srt = -np.sort(-vals, 1)
            ratio = np.where(mask.sum(1) >= 2, srt[:, 1] / srt[:, 0], 0)
            small = imp < 0.5 * ref[20]  # impurity not excited: small-amplitude state
            argmx = A0.argmax(1)
            lit = score(d[f"{reg}/A"][i], st, d[f"{reg}/ref_A"], d[f"{reg}/clean_A"], 20)
            print(f"  {reg[:4]} d={dl:5.3f} conv {conv.mean():.3f} | max<0.25REF {low.mean():.3f} max>4REF {high.mean():.3f} | "
                  f"|A_imp|<0.5 nominal {small.mean():.3f} | ratio>0.5 (conv,in band) {(conv & ~low & ~high & (ratio > 0.5)).mean():.3f} | "
                  f"argmax at imp {(argmx == 20).mean():.3f} | literal {lit.mean():.3f} | median ratio {np.median(ratio):.2f} "
                  f"| median |A_imp|/REF {np.median(imp)/REF:.2f}")
