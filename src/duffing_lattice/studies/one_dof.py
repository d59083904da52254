"""The isolated oscillator's superharmonic response (Section 3, Fig. "1DOF"): every branch of the
amplitude a, the phase gamma and the displacement amplitude u against Theta, with stability, and
points of the analytic curve checked by integrating the full 1-DOF equation from them."""

from __future__ import annotations

import numpy as np

from ..analysis.one_dof import frequency_response, validate_points
from ..cases import preset
from .base import STATUS_ATTRS, STATUS_CODES, Study, Task, Var, register

MAX_ROOTS = 5


@register
class OneDof(Study):
    name = "one-dof"
    title = "Superharmonic frequency response of the isolated Duffing oscillator, all branches"
    defaults = {
        "regimes": ["hardening", "softening"],
        "F_hardening": 700.0, "F_softening": 400.0,   # the paper reduces F for softening to converge
        "Theta_range": [0.30, 0.36],
        "n_Theta": 241,
        "a_max": 5.0,                                  # drop roots with eps a^2 > 0.25 (outside the expansion)
        "n_validation": 21,
        "validation_chunk": 7,
        "n_cycles": 500, "n_discard": 200, "points_per_cycle": 1000,
    }
    quick = {"n_Theta": 61, "n_validation": 4, "validation_chunk": 2, "n_cycles": 150, "n_discard": 60,
             "points_per_cycle": 200}

    def check(self, cfg):
        p = []
        lo, hi = cfg["Theta_range"]
        if not lo < hi:
            p.append(("Theta_range", f"must be [low, high] with low < high, got {[lo, hi]}"))
        if cfg["n_Theta"] < 2:
            p.append(("n_Theta", f"must be >= 2, got {cfg['n_Theta']}"))
        if cfg["n_validation"] < 1 or cfg["validation_chunk"] < 1:
            p.append(("n_validation", "n_validation and validation_chunk must be >= 1"))
        if not (0 < cfg["n_discard"] < cfg["n_cycles"]):
            p.append(("n_discard", "must satisfy 0 < n_discard < n_cycles"))
        return p

    def chain(self, cfg, regime):
        return preset(f"one-dof-{regime}", F=cfg[f"F_{regime}"])

    def layout(self, cfg):
        coords = {"regime": np.array(cfg["regimes"]), "Theta": np.linspace(*cfg["Theta_range"], cfg["n_Theta"]),
                  "root": np.arange(MAX_ROOTS), "point": np.arange(cfg["n_validation"])}
        d = ("regime", "Theta", "root")
        return coords, {
            "a": Var(d, np.float64, {"long_name": "amplitude a of the 3 Theta component (Eq. polar)"}),
            "gamma": Var(d, np.float64, {"long_name": "phase gamma", "units": "rad"}),
            "u_amplitude": Var(d, np.float64, {"long_name": "max_t |u| of Eq. solu_1DOF"}),
            "stable": Var(d, np.int8, {"long_name": "linearly stable (1) / unstable (0) / no root (-1)"}),
            "branch": Var(d, np.int64, {"long_name": "continuation label of the root (-1: none)"}),
            "validation_Theta": Var(("regime", "point"), np.float64, {"long_name": "Theta of the validation point"}),
            "validation_status": Var(("regime", "point"), np.int8, STATUS_ATTRS),
            "validation_u_analytic": Var(("regime", "point"), np.float64, {"long_name": "u amplitude, analytic"}),
            "validation_u_numeric": Var(("regime", "point"), np.float64,
                                        {"long_name": "max |u| of the full equation from the analytic state"}),
        }

    def validation_Thetas(self, cfg):
        lo, hi = cfg["Theta_range"]
        return np.linspace(lo, hi, cfg["n_validation"] + 2)[1:-1]

    def tasks(self, cfg):
        out, i = [], 0
        for ir, _ in enumerate(cfg["regimes"]):
            out.append(Task(i, {"regime": (ir, ir + 1), "Theta": (0, cfg["n_Theta"])}, {"kind": "response"}))
            i += 1
            for s in range(0, cfg["n_validation"], cfg["validation_chunk"]):
                e = min(cfg["n_validation"], s + cfg["validation_chunk"])
                out.append(Task(i, {"regime": (ir, ir + 1), "point": (s, e)}, {"kind": "validation"}))
                i += 1
        return out

    def compute(self, cfg, task: Task):
        regime = cfg["regimes"][task.region["regime"][0]]
        chain = self.chain(cfg, regime)
        if task.payload["kind"] == "response":
            grid = np.linspace(*cfg["Theta_range"], cfg["n_Theta"])
            fr = frequency_response(chain, grid, a_max=cfg["a_max"])
            k = min(MAX_ROOTS, fr.a.shape[1])
            pad = lambda x, fill, dt: np.concatenate(  # noqa: E731
                [x[:, :k], np.full((x.shape[0], MAX_ROOTS - k), fill, dtype=dt)], axis=1).astype(dt)
            stable = np.where(fr.valid[:, :k], fr.stable[:, :k].astype(np.int8), -1)
            return {"a": pad(fr.a, np.nan, float)[None], "gamma": pad(fr.gamma, np.nan, float)[None],
                    "u_amplitude": pad(fr.u_amplitude, np.nan, float)[None],
                    "stable": pad(stable, -1, np.int8)[None], "branch": pad(fr.branch, -1, np.int64)[None]}
        s, e = task.region["point"]
        Th = self.validation_Thetas(cfg)[s:e]
        pts = validate_points(chain, Th, which="stable", a_max=cfg["a_max"], n_cycles=cfg["n_cycles"],
                              n_discard=cfg["n_discard"], points_per_cycle=cfg["points_per_cycle"])
        first = {}
        for p in pts:  # one point per Theta: the first stable root
            first.setdefault(round(p.Theta, 12), p)
        ua = np.array([first[round(t, 12)].u_analytic if round(t, 12) in first else np.nan for t in Th])
        un = np.array([first[round(t, 12)].u_numeric if round(t, 12) in first else np.nan for t in Th])
        ok = np.array([round(t, 12) in first and first[round(t, 12)].success for t in Th])
        st = np.where(ok, STATUS_CODES["completed"], STATUS_CODES["failed"]).astype(np.int8)
        return {"validation_Theta": Th[None], "validation_u_analytic": ua[None], "validation_u_numeric": un[None],
                "validation_status": st[None]}
