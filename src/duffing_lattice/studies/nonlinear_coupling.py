"""The effect of the nonlinear coupling chi_nl (Figs. "ParamKnlNH", "ParamKnlNS"): amplitude
profiles over (C_nl^(1), Theta) from rest, no continuation, both regimes."""

from __future__ import annotations

import numpy as np

from .base import STATUS_ATTRS, Study, Task, Var, register
from .common import regime_chain, solve_many, theta_grid, theta_range_problems


@register
class NonlinearCoupling(Study):
    name = "nonlinear-coupling"
    title = "Effect of the nonlinear coupling C_nl on the localized state (from rest)"
    defaults = {
        "regimes": ["hardening", "softening"],
        "C_nl1": [0.0, 0.005, 0.01, 0.02],      # C_nl^(1) / beta, C_nl^(k) = C_nl^(1)/k^2
        "Theta_range_hardening": [0.320, 0.352],
        "Theta_range_softening": [0.300, 0.332],
        "n_Theta": 17,
        "t_max_periods": 500.0,
        "model": "order2", "terms": "derived",
        "case": {}, "backend": "fast",
    }
    quick = {"C_nl1": [0.0, 0.02], "n_Theta": 4}

    def check(self, cfg):
        p = []
        if not cfg["C_nl1"] or any(c < 0 for c in cfg["C_nl1"]):
            p.append(("C_nl1", "must be a non-empty list of numbers >= 0"))
        return p + theta_range_problems(cfg)

    def Thetas(self, cfg, regime):
        return theta_grid(cfg, regime)

    def layout(self, cfg):
        N = regime_chain(cfg["regimes"][0], cfg["case"]).N
        coords = {"regime": np.array(cfg["regimes"]), "C_nl1": np.array(cfg["C_nl1"], float),
                  "i_Theta": np.arange(cfg["n_Theta"]), "site": np.arange(N)}
        d = ("regime", "C_nl1", "i_Theta")
        return coords, {
            "status": Var(d, np.int8, STATUS_ATTRS),
            "A_abs": Var(d + ("site",), np.float64, {"long_name": "|A_n|"}),
            "u_amplitude": Var(d + ("site",), np.float64, {"long_name": "reconstructed max_t |u_n|"}),
        }

    def tasks(self, cfg):
        out, i = [], 0
        for ir, _ in enumerate(cfg["regimes"]):
            for ic, _ in enumerate(cfg["C_nl1"]):
                out.append(Task(i, {"regime": (ir, ir + 1), "C_nl1": (ic, ic + 1), "i_Theta": (0, cfg["n_Theta"])}, {}))
                i += 1
        return out

    def compute(self, cfg, task: Task):
        regime = cfg["regimes"][task.region["regime"][0]]
        C = cfg["C_nl1"][task.region["C_nl1"][0]]
        chains = [regime_chain(regime, cfg["case"], Theta=float(t), C_nl1=C) for t in self.Thetas(cfg, regime)]
        t_max = cfg["t_max_periods"] * 2 * np.pi / float(np.min(self.Thetas(cfg, regime)))
        r = solve_many(chains, model=cfg["model"], terms=cfg["terms"], t_max=t_max, backend=cfg["backend"])
        sh = (1, 1, len(chains))
        return {"status": r["status"].reshape(sh), "A_abs": np.abs(r["A"]).reshape(sh + (-1,)),
                "u_amplitude": r["u_amplitude"].reshape(sh + (-1,))}

    def finalize(self, ds, cfg):
        th = np.array([self.Thetas(cfg, r) for r in cfg["regimes"]])
        return ds.assign_coords(Theta=(("regime", "i_Theta"), th, {"long_name": "Omega / omega0"}))
