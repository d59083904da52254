"""Space-time evolution of |A_n(t)| from Eq. "soliton" (Fig. "Timeevo"): softening at Theta =
0.322 (converged), 0.324 (non-convergent periodic) and 0.326 (non-convergent chaotic), with the
amplitude profiles after the transient."""

from __future__ import annotations

import numpy as np

from ..solvers.run import simulate
from .base import STATUS_ATTRS, STATUS_CODES, Study, Task, Var, register
from .common import regime_chain


@register
class TimeEvolution(Study):
    name = "time-evolution"
    title = "Space-time evolution of |A_n(t)|: converged, periodic and irregular responses (softening)"
    defaults = {
        "regime": "softening",
        "Thetas": [0.322, 0.324, 0.326],
        "t_max": 20000.0,
        "n_times": 2000,
        "late_fraction": 0.3,
        "model": "order2", "terms": "derived",
        "case": {},
    }
    quick = {"t_max": 12000.0, "n_times": 600}

    def check(self, cfg):
        p = []
        if not cfg["Thetas"]:
            p.append(("Thetas", "must be a non-empty list"))
        if cfg["t_max"] <= 0:
            p.append(("t_max", f"must be > 0, got {cfg['t_max']}"))
        if cfg["n_times"] < 16:
            p.append(("n_times", f"must be >= 16, got {cfg['n_times']}"))
        if cfg["regime"] not in ("hardening", "softening"):
            p.append(("regime", f"must be 'hardening' or 'softening', got {cfg['regime']!r}"))
        return p

    def layout(self, cfg):
        N = regime_chain(cfg["regime"], cfg["case"]).N
        coords = {"Theta": np.array(cfg["Thetas"], float), "time": np.linspace(0.0, cfg["t_max"], cfg["n_times"]),
                  "site": np.arange(N)}
        return coords, {
            "status": Var(("Theta",), np.int8, STATUS_ATTRS),
            "A_abs": Var(("Theta", "time", "site"), np.float64, {"long_name": "|A_n(t)|", "units": "1"}),
            "late_min": Var(("Theta", "site"), np.float64, {"long_name": "min over the late window of |A_n|"}),
            "late_max": Var(("Theta", "site"), np.float64, {"long_name": "max over the late window of |A_n|"}),
            "final_A_abs": Var(("Theta", "site"), np.float64, {"long_name": "|A_n| at t_max"}),
        }

    def tasks(self, cfg):
        return [Task(i, {"Theta": (i, i + 1)}, {}) for i in range(len(cfg["Thetas"]))]

    def compute(self, cfg, task: Task):
        Th = cfg["Thetas"][task.region["Theta"][0]]
        chain = regime_chain(cfg["regime"], cfg["case"], Theta=Th)
        T = 2 * np.pi / Th
        periods = cfg["t_max"] / T
        # Store the history on a fine grid, then pick the requested times from it.
        spp = max(4, int(np.ceil(8 * cfg["n_times"] / periods)))
        r = simulate(chain, cfg["model"], periods=periods, samples_per_period=spp, terms=cfg["terms"])
        A = np.abs(r.A)
        times = np.linspace(0.0, cfg["t_max"], cfg["n_times"])
        idx = np.clip(np.searchsorted(r.t, times), 0, len(r.t) - 1)
        late = A[int((1 - cfg["late_fraction"]) * len(A)):]
        return {"status": np.array([STATUS_CODES[r.status]], np.int8), "A_abs": A[idx][None],
                "late_min": late.min(axis=0)[None], "late_max": late.max(axis=0)[None], "final_A_abs": A[-1][None]}
