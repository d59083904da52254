"""First- vs second-order predictions against the full lattice (Figs. "ValidationHardening",
"ValidationSoftening", the RMSE comparison) and the space-time validation of the appendix (Fig.
"validação_soliton_num": the order-2 solution continued in Theta against lattice points)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..analysis.validation import rmse, validate_chain
from ..solvers.run import simulate
from .base import STATUS_ATTRS, STATUS_CODES, Study, Task, Var, register
from .common import REGIMES, continuation_sweep, regime_chain


@register
class Validation(Study):
    name = "validation"
    title = "Order 1 vs order 2 against the full lattice from rest: profiles and RMSE"
    defaults = {
        "regimes": ["hardening", "softening"],
        "F": [350.0, 700.0, 1050.0],
        "lattice_method": "LSODA",
        "periods": 500, "discard": 200, "samples_per_period": 1000,
        "terms": "derived",
        "surface_regime": "hardening",
        "surface_Theta_range": [0.325, 0.345],
        "surface_n_Theta": 21,
        "surface_lattice_every": 4,
        "case": {},
    }
    quick = {"F": [350.0, 700.0], "lattice_method": "DOP853", "periods": 300, "discard": 150,
             "samples_per_period": 200, "surface_n_Theta": 5, "surface_lattice_every": 4, "regimes": ["hardening", "softening"]}

    def check(self, cfg):
        p = []
        if not cfg["F"] or any(f <= 0 for f in cfg["F"]):
            p.append(("F", "must be a non-empty list of positive accelerations (m/s^2)"))
        if not (0 <= cfg["discard"] < cfg["periods"]):
            p.append(("discard", "must satisfy 0 <= discard < periods"))
        lo, hi = cfg["surface_Theta_range"]
        if not lo < hi or cfg["surface_n_Theta"] < 2:
            p.append(("surface_Theta_range", "must be [low, high], low < high, with surface_n_Theta >= 2"))
        if cfg["surface_lattice_every"] < 1:
            p.append(("surface_lattice_every", "must be >= 1"))
        if any(r not in REGIMES for r in cfg["regimes"]) or not cfg["regimes"]:
            p.append(("regimes", f"must be a non-empty subset of {REGIMES}"))
        return p

    def layout(self, cfg):
        N = regime_chain(cfg["regimes"][0], cfg["case"]).N
        coords = {"regime": np.array(cfg["regimes"]), "F": np.array(cfg["F"], float), "site": np.arange(N),
                  "surface_Theta": np.linspace(*cfg["surface_Theta_range"], cfg["surface_n_Theta"])}
        d = ("regime", "F")
        return coords, {
            "lattice_status": Var(d, np.int8, STATUS_ATTRS),
            "order1_status": Var(d, np.int8, STATUS_ATTRS),
            "order2_status": Var(d, np.int8, STATUS_ATTRS),
            "lattice_u": Var(d + ("site",), np.float64, {"long_name": "lattice max|u_n| over the retained window"}),
            "lattice_a": Var(d + ("site",), np.float64, {"long_name": "lattice amplitude of u_n at 3 Theta"}),
            "order1_u": Var(d + ("site",), np.float64, {"long_name": "order-1 reconstructed u amplitude"}),
            "order2_u": Var(d + ("site",), np.float64, {"long_name": "order-2 reconstructed u amplitude"}),
            "order1_a": Var(d + ("site",), np.float64, {"long_name": "order-1 a = 2|A_n|"}),
            "order2_a": Var(d + ("site",), np.float64, {"long_name": "order-2 a = 2|A_n|"}),
            "surface_order2_u": Var(("surface_Theta", "site"), np.float64,
                                    {"long_name": "order-2 u amplitude, continued in Theta"}),
            "surface_order2_status": Var(("surface_Theta",), np.int8, STATUS_ATTRS),
            "surface_lattice_u": Var(("surface_Theta", "site"), np.float64,
                                     {"long_name": "lattice max|u_n| from rest (every k-th Theta, else NaN)"}),
        }

    def tasks(self, cfg):
        out, i = [], 0
        for ir, _ in enumerate(cfg["regimes"]):
            for iF, _ in enumerate(cfg["F"]):
                out.append(Task(i, {"regime": (ir, ir + 1), "F": (iF, iF + 1)}, {"kind": "profile"}))
                i += 1
        n = cfg["surface_n_Theta"]
        out.append(Task(i, {"surface_Theta": (0, n)}, {"kind": "surface"}))
        i += 1
        for j in range(0, n, cfg["surface_lattice_every"]):
            out.append(Task(i, {"surface_Theta": (j, j + 1)}, {"kind": "surface_lattice"}))
            i += 1
        return out

    def _lattice(self, cfg, chain):
        return simulate(chain, "lattice", method=cfg["lattice_method"], periods=cfg["periods"],
                        discard=cfg["discard"], samples_per_period=cfg["samples_per_period"])

    def compute(self, cfg, task: Task):
        kind = task.payload["kind"]
        if kind == "profile":
            regime = cfg["regimes"][task.region["regime"][0]]
            chain = regime_chain(regime, cfg["case"], F=cfg["F"][task.region["F"][0]])
            v = validate_chain(chain, lattice_method=cfg["lattice_method"], periods=cfg["periods"],
                               discard=cfg["discard"], samples_per_period=cfg["samples_per_period"], terms=cfg["terms"])
            sh = (1, 1)
            out = {"lattice_status": np.array([STATUS_CODES[v.lattice.status]], np.int8).reshape(sh),
                   "lattice_u": v.lattice.max_abs_u.reshape(sh + (-1,)),
                   "lattice_a": np.abs(v.lattice.harmonics[3]).reshape(sh + (-1,))}
            for m, r in (("order1", v.order1), ("order2", v.order2)):
                out[f"{m}_status"] = np.array([STATUS_CODES[r.status]], np.int8).reshape(sh)
                out[f"{m}_u"] = r.u_amplitude.reshape(sh + (-1,))
                out[f"{m}_a"] = (2 * r.A_abs).reshape(sh + (-1,))
            return out
        Thetas = np.linspace(*cfg["surface_Theta_range"], cfg["surface_n_Theta"])
        s, e = task.region["surface_Theta"]
        if kind == "surface":
            chains = [regime_chain(cfg["surface_regime"], cfg["case"], Theta=float(t)) for t in Thetas]
            r = continuation_sweep(chains, terms=cfg["terms"])
            return {"surface_order2_u": r["u_amplitude"], "surface_order2_status": r["status"]}
        chain = regime_chain(cfg["surface_regime"], cfg["case"], Theta=float(Thetas[s]))
        return {"surface_lattice_u": self._lattice(cfg, chain).max_abs_u[None]}

    def finalize(self, ds, cfg):
        # analysis.validation.rmse over the sites, for every (regime, F)
        r1 = xr.apply_ufunc(rmse, ds.order1_u, ds.lattice_u, input_core_dims=[["site"], ["site"]], vectorize=True)
        r2 = xr.apply_ufunc(rmse, ds.order2_u, ds.lattice_u, input_core_dims=[["site"], ["site"]], vectorize=True)
        ds["rmse_eps"] = r1.assign_attrs(long_name="RMSE of the order-1 u amplitude against the lattice")
        ds["rmse_eps2"] = r2.assign_attrs(long_name="RMSE of the order-2 u amplitude against the lattice")
        return ds
