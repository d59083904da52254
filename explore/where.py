import sys
import numpy as np
from duffing_lattice.analysis import readings as R
nm = sys.argv[1]
rd_h = R.Reading(band_reference="impurity_free", peak_profile="excess", ends_are_peaks=True, prominence=0.1)
d = np.load(f"explore/data/{nm}.npz")
for reg in ("hardening", "softening"):
    ref, free = d[f"{reg}/ref_A"], d[f"{reg}/clean_A"]
    for i, dl in enumerate([0.01, 0.025, 0.05, 0.1]):
        A, st = d[f"{reg}/A"][i], d[f"{reg}/status"][i]
        a = np.nan_to_num(np.abs(A))
        for lab, rd in (("literal", R.Reading()), ("hfit", rd_h)):
            ok = R.score(A, st, ref, free, 20, rd)
            am = a[ok].argmax(1) if ok.any() else np.array([], int)
            print(f"{reg[:4]} {dl:5.3f} {lab:7s} acc {ok.mean():.3f} peak at 20: {np.mean(am == 20) if am.size else np.nan:.2f} within 1: {np.mean(abs(am-20)<=1) if am.size else np.nan:.2f}"
                  f" | rejected: not-steady {np.mean(st!=0):.3f}")
