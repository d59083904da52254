"""Soliton nucleation against disorder and frequency with numerical continuation (Fig.
"Prova_de_soliton" and its positive-disorder twin, Fig. "prova_de_solitonIMPpos").

Panels (a, c): Theta fixed at the regime's value, the disorder f(20)/omega0^2 varied; panels
(b, d): the disorder fixed, Theta varied. Each sweep runs up and down, every point starting from
its neighbour's state. Points that do not meet the steady-state criterion are the paper's gray
region.
"""

from __future__ import annotations

import numpy as np

from .base import STATUS_ATTRS, Study, Task, Var, register
from .common import REGIMES, continuation_sweep, regime_chain, theta_grid, theta_range_problems

POLARITIES = ("negative", "positive")
PANELS = ("disorder", "Theta")
DIRECTIONS = ("up", "down")


@register
class DisorderSweep(Study):
    name = "disorder-sweep"
    title = "Soliton nucleation against disorder and frequency, numerical continuation"
    defaults = {
        "regimes": ["hardening", "softening"],
        "polarities": ["negative", "positive"],
        "Theta_hardening": 0.336, "Theta_softening": 0.312,
        "disorder": -0.05,                       # f(20)/omega0^2 for the Theta panels (sign set by polarity)
        "disorder_max": 0.10,                    # |f(20)|/omega0^2 range of the disorder panels
        "n_disorder": 41,
        "Theta_range_hardening": [0.320, 0.352],
        "Theta_range_softening": [0.300, 0.332],
        "n_Theta": 41,
        "t_max_periods": 500.0,
        "model": "order2", "terms": "derived",
        "case": {}, "backend": "fast",
    }
    quick = {"n_disorder": 6, "n_Theta": 6, "polarities": ["negative"]}

    def check(self, cfg):
        p = []
        if cfg["n_disorder"] < 2:
            p.append(("n_disorder", f"must be >= 2 (an empty or single-point range), got {cfg['n_disorder']}"))
        p += theta_range_problems(cfg)
        if any(x not in POLARITIES for x in cfg["polarities"]) or not cfg["polarities"]:
            p.append(("polarities", f"must be a non-empty subset of {POLARITIES}"))
        if any(x not in REGIMES for x in cfg["regimes"]) or not cfg["regimes"]:
            p.append(("regimes", f"must be a non-empty subset of {REGIMES}"))
        return p

    def values(self, cfg, regime: str, polarity: str, panel: str) -> np.ndarray:
        sgn = -1.0 if polarity == "negative" else 1.0
        if panel == "disorder":
            return sgn * np.linspace(0.0, cfg["disorder_max"], cfg["n_disorder"])
        return theta_grid(cfg, regime)

    def layout(self, cfg):
        N = regime_chain(cfg["regimes"][0], cfg["case"]).N
        coords = {"regime": np.array(cfg["regimes"]), "polarity": np.array(cfg["polarities"]),
                  "direction": np.array(DIRECTIONS), "i_disorder": np.arange(cfg["n_disorder"]),
                  "i_Theta": np.arange(cfg["n_Theta"]), "site": np.arange(N)}
        v = {}
        for panel, idim in (("disorder", "i_disorder"), ("Theta", "i_Theta")):
            d = ("regime", "polarity", "direction", idim)
            v[f"{panel}_sweep_status"] = Var(d, np.int8, STATUS_ATTRS)
            v[f"{panel}_sweep_A_abs"] = Var(d + ("site",), np.float64, {"long_name": "|A_n|"})
            v[f"{panel}_sweep_u_amplitude"] = Var(d + ("site",), np.float64, {"long_name": "reconstructed max_t |u_n|"})
            v[f"{panel}_sweep_E_c"] = Var(d + ("site",), np.float64, {"long_name": "E_c (Eq. E_c)"})
        return coords, v

    def tasks(self, cfg):
        out, i = [], 0
        for ir, _ in enumerate(cfg["regimes"]):
            for ip, _ in enumerate(cfg["polarities"]):
                for panel, idim, n in (("disorder", "i_disorder", cfg["n_disorder"]), ("Theta", "i_Theta", cfg["n_Theta"])):
                    for idr, _ in enumerate(DIRECTIONS):
                        out.append(Task(i, {"regime": (ir, ir + 1), "polarity": (ip, ip + 1), "direction": (idr, idr + 1),
                                            idim: (0, n)}, {"panel": panel}))
                        i += 1
        return out

    def compute(self, cfg, task: Task):
        regime = cfg["regimes"][task.region["regime"][0]]
        polarity = cfg["polarities"][task.region["polarity"][0]]
        direction = DIRECTIONS[task.region["direction"][0]]
        panel = task.payload["panel"]
        vals = self.values(cfg, regime, polarity, panel)
        order = np.arange(len(vals)) if direction == "up" else np.arange(len(vals))[::-1]
        sgn = -1.0 if polarity == "negative" else 1.0
        chains = []
        for j in order:
            if panel == "disorder":
                chains.append(regime_chain(regime, cfg["case"], Theta=cfg[f"Theta_{regime}"], disorder=float(vals[j])))
            else:
                chains.append(regime_chain(regime, cfg["case"], Theta=float(vals[j]), disorder=sgn * abs(cfg["disorder"])))
        t_max = cfg["t_max_periods"] * 2 * np.pi / chains[0].Theta
        r = continuation_sweep(chains, model=cfg["model"], terms=cfg["terms"], t_max=t_max, backend=cfg["backend"])
        inv = np.argsort(order)  # store in grid order
        sh = (1, 1, 1, len(vals))
        return {f"{panel}_sweep_status": r["status"][inv].reshape(sh),
                f"{panel}_sweep_A_abs": np.abs(r["A"])[inv].reshape(sh + (-1,)),
                f"{panel}_sweep_u_amplitude": r["u_amplitude"][inv].reshape(sh + (-1,)),
                f"{panel}_sweep_E_c": r["E_c"][inv].reshape(sh + (-1,))}

    def finalize(self, ds, cfg):
        dis = np.array([self.values(cfg, "hardening", p, "disorder") for p in cfg["polarities"]])
        th = np.array([self.values(cfg, r, "negative", "Theta") for r in cfg["regimes"]])
        ds = ds.assign_coords(disorder=(("polarity", "i_disorder"), dis, {"long_name": "f(20) / omega0^2"}),
                              Theta=(("regime", "i_Theta"), th, {"long_name": "Omega / omega0"}))
        return ds
