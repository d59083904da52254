"""Whole branches without time stepping: pseudo-arclength continuation in Theta of the order-2
steady states, with stability, folds and Hopf points (solvers/continuation.py).

Cases: the isolated oscillator through its folds (compared with the polynomial roots of
analysis/one_dof.py) and the chain's branches of both regimes, started from the time-domain
state from rest at each end of the interval (localized and extended branches), to be overlaid on
the time-domain ``disorder-sweep`` results.
"""

from __future__ import annotations

import numpy as np

from ..analysis.one_dof import frequency_response
from ..cases import preset
from ..solvers.continuation import continuation
from .base import STATUS_ATTRS, STATUS_CODES, Study, Task, Var, register
from .common import regime_chain

SPECIAL_KINDS = {"fold": 0, "hopf": 1, "branch_point": 2}
MAX_SPECIAL = 32


@register
class Continuation(Study):
    name = "continuation"
    title = "Pseudo-arclength continuation in Theta: stable and unstable branches, folds and Hopf points"
    defaults = {
        "cases": ["one-dof-hardening", "chain-hardening-up", "chain-hardening-down",
                  "chain-softening-up", "chain-softening-down"],
        "one_dof_Theta": [0.338, 0.345],
        "Theta_range_hardening": [0.320, 0.352],
        "Theta_range_softening": [0.300, 0.332],
        "max_points": 2000,
        "ds": 0.0005,
        "model": "order2", "terms": "derived",
        "case": {},
    }
    quick = {"max_points": 400, "cases": ["one-dof-hardening", "chain-hardening-up", "chain-softening-down"]}

    def check(self, cfg):
        p = []
        ok = {"one-dof-hardening"} | {f"chain-{r}-{d}" for r in ("hardening", "softening") for d in ("up", "down")}
        bad = [c for c in cfg["cases"] if c not in ok]
        if bad or not cfg["cases"]:
            p.append(("cases", f"must be a non-empty subset of {sorted(ok)}, got {cfg['cases']}"))
        if cfg["max_points"] < 2:
            p.append(("max_points", "must be >= 2"))
        for k in ("one_dof_Theta", "Theta_range_hardening", "Theta_range_softening"):
            lo, hi = cfg[k]
            if not lo < hi:
                p.append((k, f"must be [low, high] with low < high, got {[lo, hi]}"))
        return p

    def layout(self, cfg):
        coords = {"case": np.array(cfg["cases"]), "point": np.arange(cfg["max_points"]),
                  "special": np.arange(MAX_SPECIAL)}
        d = ("case", "point")
        return coords, {
            "status": Var(("case",), np.int8, STATUS_ATTRS),
            "Theta": Var(d, np.float64, {"long_name": "Omega / omega0 along the branch"}),
            "max_abs_A": Var(d, np.float64, {"long_name": "max_n |A_n|"}),
            "u_amplitude": Var(d, np.float64, {"long_name": "u amplitude at the disordered site"}),
            "E_c": Var(d, np.float64, {"long_name": "E_c at the disordered site"}),
            "n_unstable": Var(d, np.int64, {"long_name": "eigenvalues with positive real part (-1: no point)"}),
            "iterations": Var(d, np.int64, {"long_name": "Newton iterations"}),
            "one_dof_root_distance": Var(d, np.float64,
                                         {"long_name": "|a - nearest polynomial root| (1-DOF cases)"}),
            "special_kind": Var(("case", "special"), np.int64,
                                {"long_name": "special point: 0 fold, 1 Hopf, 2 branch point (-1: none)"}),
            "special_Theta": Var(("case", "special"), np.float64, {"long_name": "Theta of the special point"}),
            "special_low": Var(("case", "special"), np.float64, {"long_name": "Theta interval containing it, low"}),
            "special_high": Var(("case", "special"), np.float64, {"long_name": "Theta interval containing it, high"}),
        }

    def tasks(self, cfg):
        return [Task(i, {"case": (i, i + 1)}, {}) for i in range(len(cfg["cases"]))]

    def compute(self, cfg, task: Task):
        name = cfg["cases"][task.region["case"][0]]
        if name.startswith("one-dof"):
            chain = preset(name)
            lo, hi = cfg["one_dof_Theta"]
            start, stop = lo, hi
        else:
            _, regime, direction = name.split("-")
            lo, hi = cfg[f"Theta_range_{regime}"]
            start, stop = (lo, hi) if direction == "up" else (hi, lo)
            chain = regime_chain(regime, cfg["case"])
        chain = chain.replace(Theta=start)
        M = cfg["max_points"]
        br = continuation(chain, "Theta", start, stop, model=cfg["model"], terms=cfg["terms"], max_points=M,
                          ds=cfg["ds"])
        n = min(M, len(br.p))
        pad = lambda x, fill, dt: np.concatenate([np.asarray(x[:n], dtype=dt), np.full(M - n, fill, dtype=dt)])  # noqa: E731
        dist = np.full(M, np.nan)
        if name.startswith("one-dof"):
            fr = frequency_response(chain, br.p[:n], a_max=5.0)
            a = 2.0 * np.asarray(br.max_abs_A[:n])
            dist[:n] = np.nanmin(np.abs(fr.a - a[:, None]), axis=1)
        sk = np.full(MAX_SPECIAL, -1, np.int64)
        sT, sl, sh = (np.full(MAX_SPECIAL, np.nan) for _ in range(3))
        for j, sp in enumerate(br.special_points[:MAX_SPECIAL]):
            sk[j] = SPECIAL_KINDS.get(sp.kind, 2)
            sT[j] = sp.param
            sl[j], sh[j] = min(sp.interval), max(sp.interval)
        # "completed": the interval's end was reached; "max_points": stopped short; "failed".
        status = {"completed": "completed", "max_points": "not_converged"}.get(br.status, "failed")
        return {"status": np.array([STATUS_CODES[status]], np.int8), "Theta": pad(br.p, np.nan, float)[None],
                "max_abs_A": pad(br.max_abs_A, np.nan, float)[None], "u_amplitude": pad(br.u_amplitude, np.nan, float)[None],
                "E_c": pad(br.E_c, np.nan, float)[None], "n_unstable": pad(br.n_unstable, -1, np.int64)[None],
                "iterations": pad(br.iterations, -1, np.int64)[None], "one_dof_root_distance": dist[None],
                "special_kind": sk[None], "special_Theta": sT[None], "special_low": sl[None], "special_high": sh[None]}
