"""The isolated oscillator's superharmonic response (Section 3, Fig. "1DOF"): every branch of the
amplitude a, the phase gamma and the displacement amplitude u against Theta, with stability, and
points of the analytic curve checked by integrating the full 1-DOF equation from them."""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from ..analysis.one_dof import FOLD_OFFSETS, fold_points, fold_refined_grid, frequency_response, validate_points
from ..cases import preset
from ..errors import ParameterError
from ..params import Chain
from ..status import Status
from .base import Study, Task, TaskResult, Var, register, status_var
from .common import raise_problems
from .fields import Method, PosInt, Positive, Regimes, StudyConfig, ThetaRange

MAX_ROOTS = 5
#: Folds stored per regime (the figure marks them; the trace grid is refined around them).
MAX_FOLDS = 4


class OneDofConfig(StudyConfig):
    """Settings of the one-dof study (defaults: the paper's Fig. "1DOF")."""

    regimes: Regimes = ("hardening", "softening")
    F_hardening: Positive = 700.0
    #: The paper reduces F for softening to converge.
    F_softening: Positive = 400.0
    Theta_range: ThetaRange = (0.30, 0.36)
    n_Theta: Annotated[int, Field(strict=True, ge=2)] = 241
    #: Drop roots with eps a^2 > 0.25 (outside the expansion).
    a_max: Positive = 5.0
    n_validation: PosInt = 21
    validation_chunk: PosInt = 7
    n_cycles: PosInt = 500
    n_discard: PosInt = 200
    points_per_cycle: Annotated[int, Field(strict=True, ge=8)] = 1000
    #: Integrator of the validation points: DOP853 runs them as one compiled batch; "LSODA" is the
    #: paper's integrator (scipy, one point at a time). Both at rtol 1e-6, atol 1e-8.
    validation_method: Method = "DOP853"

    #: Grid of the fold search (bisection to 1e-12 from there); see analysis.one_dof.fold_refined_grid.
    n_fold_search: Annotated[int, Field(strict=True, ge=3)] = 601

    QUICK = MappingProxyType({"n_Theta": 121, "n_validation": 4, "validation_chunk": 2, "n_cycles": 150,
                              "n_discard": 60, "points_per_cycle": 200})

    @model_validator(mode="after")
    def _rules(self) -> OneDofConfig:
        p: list[tuple[str, str]] = []
        if not self.n_discard < self.n_cycles:
            p.append(("n_discard", f"must satisfy 0 < n_discard < n_cycles, got {self.n_discard} >= {self.n_cycles}"))
        for r in self.regimes:
            key = f"F_{r}"
            try:
                chain = preset(f"one-dof-{r}", F=getattr(self, key))
                for th in np.linspace(*self.Theta_range, self.n_Theta):
                    chain.replace(Theta=float(th)).check_amplitude_chain()
            except ParameterError as exc:
                p += [("Theta_range" if n in ("Theta", "Omega") else key if n == "F" else n, m)
                      for n, m in exc.problems]
        raise_problems(p)
        return self


@register
class OneDof(Study[OneDofConfig]):
    name = "one-dof"
    title = "Superharmonic frequency response of the isolated Duffing oscillator, all branches"
    Config = OneDofConfig

    def chain(self, cfg: OneDofConfig, regime: str) -> Chain:
        return preset(f"one-dof-{regime}", F=getattr(cfg, f"F_{regime}"))

    def layout(self, cfg: OneDofConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        n_trace = cfg.n_Theta + 2 * len(FOLD_OFFSETS) * MAX_FOLDS
        coords = {"regime": np.array(cfg.regimes), "Theta": np.linspace(*cfg.Theta_range, cfg.n_Theta),
                  "root": np.arange(MAX_ROOTS), "point": np.arange(cfg.n_validation),
                  "trace": np.arange(n_trace), "fold": np.arange(MAX_FOLDS)}
        d = ("regime", "Theta", "root")
        t = ("regime", "trace", "root")
        f = ("regime", "fold")
        return coords, {
            # The curve as the figure draws it: the uniform grid plus points refined around each
            # fold (NaN-padded to a fixed length), and the folds themselves (double roots).
            "trace_Theta": Var(("regime", "trace"), np.float64, {"long_name": "Theta of the fold-refined grid"}),
            "trace_a": Var(t, np.float64, {"long_name": "amplitude a on the fold-refined grid"}),
            "trace_gamma": Var(t, np.float64, {"long_name": "phase gamma on the fold-refined grid", "units": "rad"}),
            "trace_u_amplitude": Var(t, np.float64, {"long_name": "max_t |u| on the fold-refined grid"}),
            "trace_stable": Var(t, np.int8, {"long_name": "stable (1) / unstable (0) / no root (-1)"}),
            "trace_branch": Var(t, np.int64, {"long_name": "continuation label of the root (-1: none)"}),
            "fold_Theta": Var(f, np.float64, {"long_name": "Theta of a fold (saddle-node), NaN: none"}),
            "fold_a": Var(f, np.float64, {"long_name": "a at the fold (double root)"}),
            "fold_gamma": Var(f, np.float64, {"long_name": "gamma at the fold", "units": "rad"}),
            "fold_u_amplitude": Var(f, np.float64, {"long_name": "max_t |u| at the fold"}),
            "a": Var(d, np.float64, {"long_name": "amplitude a of the 3 Theta component (Eq. polar)"}),
            "gamma": Var(d, np.float64, {"long_name": "phase gamma", "units": "rad"}),
            "u_amplitude": Var(d, np.float64, {"long_name": "max_t |u| of Eq. solu_1DOF"}),
            "stable": Var(d, np.int8, {"long_name": "linearly stable (1) / unstable (0) / no root (-1)"}),
            "branch": Var(d, np.int64, {"long_name": "continuation label of the root (-1: none)"}),
            "validation_Theta": Var(("regime", "point"), np.float64, {"long_name": "Theta of the validation point"}),
            "validation_status": status_var(("regime", "point")),
            "validation_u_analytic": Var(("regime", "point"), np.float64, {"long_name": "u amplitude, analytic"}),
            "validation_u_numeric": Var(("regime", "point"), np.float64,
                                        {"long_name": "max |u| of the full equation from the analytic state"}),
        }

    RESPONSE_VARS = ("a", "gamma", "u_amplitude", "stable", "branch", "trace_Theta", "trace_a", "trace_gamma",
                     "trace_u_amplitude", "trace_stable", "trace_branch", "fold_Theta", "fold_a", "fold_gamma",
                     "fold_u_amplitude")
    VALIDATION_VARS = ("validation_Theta", "validation_status", "validation_u_analytic", "validation_u_numeric")

    def validation_Thetas(self, cfg: OneDofConfig) -> np.ndarray:
        lo, hi = cfg.Theta_range
        return np.linspace(lo, hi, cfg.n_validation + 2)[1:-1]

    def tasks(self, cfg: OneDofConfig) -> list[Task]:
        out: list[Task] = []
        i = 0
        for ir, _ in enumerate(cfg.regimes):
            out.append(Task(i, {"regime": (ir, ir + 1), "Theta": (0, cfg.n_Theta)}, {"kind": "response"},
                            self.RESPONSE_VARS))
            i += 1
            for s in range(0, cfg.n_validation, cfg.validation_chunk):
                e = min(cfg.n_validation, s + cfg.validation_chunk)
                out.append(Task(i, {"regime": (ir, ir + 1), "point": (s, e)}, {"kind": "validation"},
                                self.VALIDATION_VARS))
                i += 1
        return out

    def compute(self, cfg: OneDofConfig, task: Task) -> TaskResult:
        regime = cfg.regimes[task.region["regime"][0]]
        chain = self.chain(cfg, regime)
        if task.payload["kind"] == "response":
            return TaskResult(self._response(cfg, chain))
        s, e = task.region["point"]  # a validation task
        Th = self.validation_Thetas(cfg)[s:e]
        pts = validate_points(chain, Th.tolist(), which="stable", a_max=cfg.a_max, n_cycles=cfg.n_cycles,
                              n_discard=cfg.n_discard, points_per_cycle=cfg.points_per_cycle,
                              method=cfg.validation_method)
        first: dict[float, Any] = {}
        for p in pts:  # one point per Theta: the first stable root
            first.setdefault(round(p.Theta, 12), p)
        ua = np.array([first[round(t, 12)].u_analytic if round(t, 12) in first else np.nan for t in Th])
        un = np.array([first[round(t, 12)].u_numeric if round(t, 12) in first else np.nan for t in Th])
        ok = np.array([round(t, 12) in first and first[round(t, 12)].success for t in Th])
        st = np.where(ok, int(Status.COMPLETED), int(Status.FAILED)).astype(np.int8)
        failures = {f"{regime}/Theta={t:.6g}": ("failed: no stable root" if round(t, 12) not in first
                                                  else "failed: the full equation's run did not succeed")
                    for t, good in zip(Th, ok, strict=True) if not good}
        return TaskResult({"validation_Theta": Th[None], "validation_u_analytic": ua[None],
                           "validation_u_numeric": un[None], "validation_status": st[None]}, failures)


    def _response(self, cfg: OneDofConfig, chain: Chain) -> dict[str, np.ndarray]:
        """Every root on the uniform grid (the ``Theta`` coordinate) and on the fold-refined grid
        (``trace_*``, what the figure draws: every branch, folds marked), from one root solve: the
        uniform grid is part of the refined one."""
        grid, folds = fold_refined_grid(chain, *cfg.Theta_range, cfg.n_Theta, a_max=cfg.a_max,
                                        n_search=cfg.n_fold_search, max_folds=MAX_FOLDS)
        n_trace = cfg.n_Theta + 2 * len(FOLD_OFFSETS) * MAX_FOLDS
        fr = frequency_response(chain, grid.tolist(), a_max=cfg.a_max)
        k = min(MAX_ROOTS, fr.a.shape[1])
        n = grid.size
        uniform = np.searchsorted(grid, np.linspace(*cfg.Theta_range, cfg.n_Theta))
        stable = np.where(fr.valid[:, :k], fr.stable[:, :k].astype(np.int8), -1)

        def pad2(x: np.ndarray, fill: float, dt: type) -> tuple[np.ndarray, np.ndarray]:
            out: np.ndarray = np.full((n_trace, MAX_ROOTS), fill, dtype=dt)
            out[:n, :k] = x[:, :k]
            return out[None], out[:n][uniform][None]

        th = np.full(n_trace, np.nan)
        th[:n] = grid
        fp = np.full((4, MAX_FOLDS), np.nan)
        for j, pt in enumerate(fold_points(chain, folds, a_max=cfg.a_max)):
            fp[:, j] = pt
        values = {"trace_Theta": th[None], "fold_Theta": fp[0][None], "fold_a": fp[1][None],
                  "fold_gamma": fp[2][None], "fold_u_amplitude": fp[3][None]}
        for name, x, fill, dt in (("a", fr.a, np.nan, float), ("gamma", fr.gamma, np.nan, float),
                                  ("u_amplitude", fr.u_amplitude, np.nan, float), ("stable", stable, -1, np.int8),
                                  ("branch", fr.branch, -1, np.int64)):
            values[f"trace_{name}"], values[name] = pad2(x, fill, dt)
        return values
