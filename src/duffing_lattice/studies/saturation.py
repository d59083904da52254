"""Saturation of the number of oscillators (Figs. "HardeningFig5", "SofteningFig5"): log10 E_c of
the disordered oscillator (Eq. "E_c") over (Theta, N) for several couplings C_l^(1), from rest,
without numerical continuation."""

from __future__ import annotations

import numpy as np

from .base import STATUS_ATTRS, Study, Task, Var, register
from .common import disordered_site, regime_chain, solve_many, theta_grid, theta_range_problems


@register
class Saturation(Study):
    name = "saturation"
    title = "Saturation in the number of oscillators: log10 E_c of the disordered oscillator over (Theta, N)"
    defaults = {
        "regimes": ["hardening", "softening"],
        "C_l1": [0.01, 0.025, 0.05],
        "N": [5, 9, 13, 17, 21, 25, 29, 33, 37, 41, 45, 49],
        "Theta_range_hardening": [0.320, 0.352],
        "Theta_range_softening": [0.300, 0.332],
        "n_Theta": 33,
        "t_max_periods": 500.0,
        "model": "order2", "terms": "derived",
        "case": {}, "backend": "fast",
    }
    quick = {"C_l1": [0.025], "N": [9, 21, 41], "n_Theta": 5}

    def check(self, cfg):
        p = []
        if not cfg["N"] or any((not isinstance(n, int)) or n < 1 for n in cfg["N"]):
            p.append(("N", f"must be a non-empty list of integers >= 1, got {cfg['N']}"))
        if not cfg["C_l1"]:
            p.append(("C_l1", "must be a non-empty list"))
        return p + theta_range_problems(cfg)

    def Thetas(self, cfg, regime):
        return theta_grid(cfg, regime)

    def layout(self, cfg):
        coords = {"regime": np.array(cfg["regimes"]), "C_l1": np.array(cfg["C_l1"], float),
                  "N": np.array(cfg["N"]), "i_Theta": np.arange(cfg["n_Theta"])}
        d = ("regime", "C_l1", "N", "i_Theta")
        return coords, {
            "status": Var(d, np.int8, STATUS_ATTRS),
            "E_c": Var(d, np.float64, {"long_name": "E_c of the disordered oscillator (Eq. E_c)", "units": "1"}),
            "A_abs_site": Var(d, np.float64, {"long_name": "|A| at the disordered oscillator"}),
            "u_amplitude_site": Var(d, np.float64, {"long_name": "u amplitude at the disordered oscillator"}),
        }

    def tasks(self, cfg):
        out, i = [], 0
        for ir, _ in enumerate(cfg["regimes"]):
            for ic, _ in enumerate(cfg["C_l1"]):
                for iN, _ in enumerate(cfg["N"]):
                    out.append(Task(i, {"regime": (ir, ir + 1), "C_l1": (ic, ic + 1), "N": (iN, iN + 1),
                                        "i_Theta": (0, cfg["n_Theta"])}, {}))
                    i += 1
        return out

    def compute(self, cfg, task: Task):
        regime = cfg["regimes"][task.region["regime"][0]]
        C = cfg["C_l1"][task.region["C_l1"][0]]
        N = cfg["N"][task.region["N"][0]]
        alpha = min(3, N - 1)
        chains = [regime_chain(regime, cfg["case"], Theta=float(Th), N=N, C_l1=C, alpha=alpha)
                  for Th in self.Thetas(cfg, regime)]
        n0 = disordered_site(chains[0])
        t_max = cfg["t_max_periods"] * 2 * np.pi / float(np.min(self.Thetas(cfg, regime)))
        r = solve_many(chains, model=cfg["model"], terms=cfg["terms"], t_max=t_max, backend=cfg["backend"])
        sh = (1, 1, 1, len(chains))
        return {"status": r["status"].reshape(sh), "E_c": r["E_c"][:, n0].reshape(sh),
                "A_abs_site": np.abs(r["A"][:, n0]).reshape(sh), "u_amplitude_site": r["u_amplitude"][:, n0].reshape(sh)}

    def finalize(self, ds, cfg):
        th = np.array([self.Thetas(cfg, r) for r in cfg["regimes"]])
        ds = ds.assign_coords(Theta=(("regime", "i_Theta"), th, {"long_name": "Omega / omega0"}))
        ds["log10_E_c"] = np.log10(ds["E_c"]).assign_attrs(long_name="log10 E_c of the disordered oscillator")
        return ds
