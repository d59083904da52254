"""Disorder switched on and off in time on the full lattice (Fig. "TimeResponse").

The lattice starts from rest without disorder; at ``on_period`` the disorder f(20) = -0.06 k_l is
switched on, at ``off_period`` it is removed; the state is carried across the switches
(continuation in time). Stored: the envelope max|u_n| per forcing period over (time, site) and
the time response of the perturbed oscillator.
"""

from __future__ import annotations

import numpy as np

from ..equations.lattice import Lattice
from ..solvers.reference import PeriodEnvelope, integrate
from .base import STATUS_ATTRS, STATUS_CODES, Study, Task, Var, register
from .common import REGIMES, disordered_site, regime_chain


@register
class DisorderToggle(Study):
    name = "disorder-toggle"
    title = "Disorder switched on and off: induced localization and delocalization (full lattice)"
    defaults = {
        "regimes": ["hardening", "softening"],
        "Theta_hardening": 0.336, "Theta_softening": 0.312,
        "disorder": -0.06,
        "on_period": 200, "off_period": 800, "periods": 1400,
        "samples_per_period": 24,
        "method": "LSODA", "rtol": 1e-6, "atol": 1e-8,
        "case": {},
    }
    quick = {"on_period": 30, "off_period": 130, "periods": 230, "method": "DOP853"}

    def check(self, cfg):
        p = []
        if not (0 <= cfg["on_period"] < cfg["off_period"] <= cfg["periods"]):
            p.append(("on_period/off_period", "must satisfy 0 <= on_period < off_period <= periods"))
        if cfg["samples_per_period"] < 8:
            p.append(("samples_per_period", "must be >= 8"))
        if any(r not in REGIMES for r in cfg["regimes"]) or not cfg["regimes"]:
            p.append(("regimes", f"must be a non-empty subset of {REGIMES}"))
        return p

    def layout(self, cfg):
        N = regime_chain(cfg["regimes"][0], cfg["case"]).N
        M = cfg["periods"] * cfg["samples_per_period"]
        coords = {"regime": np.array(cfg["regimes"]), "period": np.arange(cfg["periods"]), "site": np.arange(N),
                  "i_time": np.arange(M)}
        return coords, {
            "status": Var(("regime",), np.int8, STATUS_ATTRS),
            "envelope": Var(("regime", "period", "site"), np.float64, {"long_name": "max |u_n| over the forcing period"}),
            "u_probe": Var(("regime", "i_time"), np.float64, {"long_name": "u of the perturbed oscillator"}),
            "t_probe": Var(("regime", "i_time"), np.float64, {"long_name": "t (dimensionless)"}),
        }

    def tasks(self, cfg):
        return [Task(i, {"regime": (i, i + 1)}, {}) for i in range(len(cfg["regimes"]))]

    def compute(self, cfg, task: Task):
        regime = cfg["regimes"][task.region["regime"][0]]
        on = regime_chain(regime, cfg["case"], Theta=cfg[f"Theta_{regime}"], disorder=cfg["disorder"])
        off = on.replace(mu=0.0)
        T = 2 * np.pi / on.Theta
        probe = disordered_site(on)
        env = PeriodEnvelope(on.N, T, cfg["periods"], cfg["samples_per_period"], probe)
        y = np.zeros(2 * on.N)
        env.initial(0.0, y)
        status = "converged"
        t0 = 0.0
        for chain, p_end in ((off, cfg["on_period"]), (on, cfg["off_period"]), (off, cfg["periods"])):
            t1 = p_end * T
            if t1 <= t0:
                continue
            o = integrate(Lattice(chain).rhs, t0, y, t1, method=cfg["method"], rtol=cfg["rtol"], atol=cfg["atol"],
                          observers=[env], bound=1e3)
            if o.reason in ("diverged", "failed"):
                status = o.reason
                break
            y, t0 = o.y, o.t
        else:
            status = "completed"
        return {"status": np.array([STATUS_CODES[status]], np.int8), "envelope": env.envelope[None],
                "u_probe": env.trace[None], "t_probe": env.t[None]}
