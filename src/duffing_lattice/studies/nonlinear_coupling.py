"""The effect of the nonlinear coupling chi_nl (Figs. "ParamKnlNH", "ParamKnlNS"): amplitude
profiles over (C_nl^(1), Theta) from rest, no continuation, both regimes."""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any

import numpy as np
import xarray as xr
from pydantic import Field, model_validator

from ..solvers.results import observable_attrs
from .base import Study, Task, TaskResult, Var, register, status_var
from .common import chain_problems, raise_problems, regime_chain, sample_failures, solve_many, theta_grid
from .fields import (AmplitudeModel, Backend, Distinct, NonEmpty, NonNegative, Positive, Regimes, StudyConfig,
                     Terms, ThetaRange)


class NonlinearCouplingConfig(StudyConfig):
    """Settings of the nonlinear-coupling study (defaults: the paper's Figs. "ParamKnlNH/NS")."""

    regimes: Regimes = ("hardening", "softening")
    #: C_nl^(1) / beta, C_nl^(k) = C_nl^(1)/k^2
    C_nl1: Annotated[tuple[NonNegative, ...], NonEmpty, Distinct] = (0.0, 0.005, 0.01, 0.02)
    Theta_range_hardening: ThetaRange = (0.320, 0.352)
    Theta_range_softening: ThetaRange = (0.300, 0.332)
    n_Theta: Annotated[int, Field(strict=True, ge=2)] = 17
    t_max_periods: Positive = 500.0
    model: AmplitudeModel = "order2"
    terms: Terms = "derived"
    case: dict[str, Any] = Field(default_factory=dict)
    backend: Backend = "fast"

    QUICK = MappingProxyType({"C_nl1": [0.0, 0.02], "n_Theta": 9})

    @model_validator(mode="after")
    def _chains(self) -> NonlinearCouplingConfig:
        p: list[tuple[str, str]] = []
        for r in self.regimes:
            key = f"Theta_range_{r}"
            p += chain_problems(r, self.case, Thetas=theta_grid(getattr(self, key), self.n_Theta), Theta_field=key)
            for C in self.C_nl1:
                p += chain_problems(r, self.case, {"C_nl1": ("C_nl1", C)})
        raise_problems(p)
        return self


@register
class NonlinearCoupling(Study[NonlinearCouplingConfig]):
    name = "nonlinear-coupling"
    title = "Effect of the nonlinear coupling C_nl on the localized state (from rest)"
    Config = NonlinearCouplingConfig

    def Thetas(self, cfg: NonlinearCouplingConfig, regime: str) -> np.ndarray:
        return theta_grid(getattr(cfg, f"Theta_range_{regime}"), cfg.n_Theta)

    def layout(self, cfg: NonlinearCouplingConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        N = regime_chain(cfg.regimes[0], cfg.case).N
        coords = {"regime": np.array(cfg.regimes), "C_nl1": np.array(cfg.C_nl1, float),
                  "i_Theta": np.arange(cfg.n_Theta), "site": np.arange(N)}
        d = ("regime", "C_nl1", "i_Theta")
        return coords, {
            "status": status_var(d),
            "A_abs": Var(d + ("site",), np.float64, observable_attrs("A_abs", long_name="|A_n| in the steady state")),
            "u_amplitude": Var(d + ("site",), np.float64, observable_attrs("u_amplitude")),
        }

    def tasks(self, cfg: NonlinearCouplingConfig) -> list[Task]:
        out, i = [], 0
        for ir, _ in enumerate(cfg.regimes):
            for ic, _ in enumerate(cfg.C_nl1):
                out.append(Task(i, {"regime": (ir, ir + 1), "C_nl1": (ic, ic + 1), "i_Theta": (0, cfg.n_Theta)}, {}))
                i += 1
        return out

    def compute(self, cfg: NonlinearCouplingConfig, task: Task) -> TaskResult:
        regime = cfg.regimes[task.region["regime"][0]]
        C = cfg.C_nl1[task.region["C_nl1"][0]]
        Thetas = self.Thetas(cfg, regime)
        chains = [regime_chain(regime, cfg.case, Theta=float(t), C_nl1=C) for t in Thetas]
        t_max = cfg.t_max_periods * 2 * np.pi / float(np.min(Thetas))
        r = solve_many(chains, model=cfg.model, terms=cfg.terms, t_max=t_max, backend=cfg.backend)
        sh = (1, 1, len(chains))
        return TaskResult({"status": r["status"].reshape(sh), "A_abs": np.abs(r["A"]).reshape(sh + (-1,)),
                           "u_amplitude": r["u_amplitude"].reshape(sh + (-1,))},
                          sample_failures(r.failures, lambda k: f"{regime}/C_nl1={C:g}/Theta={Thetas[k]:.6g}"))

    def finalize(self, ds: xr.Dataset, cfg: NonlinearCouplingConfig) -> xr.Dataset:
        th = np.array([self.Thetas(cfg, r) for r in cfg.regimes])
        return ds.assign_coords(Theta=(("regime", "i_Theta"), th, {"long_name": "Omega / omega0"}))
