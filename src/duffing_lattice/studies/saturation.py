"""Saturation of the number of oscillators (Figs. "HardeningFig5", "SofteningFig5"): log10 E_c of
the disordered oscillator (Eq. "E_c") over (Theta, N) for several couplings C_l^(1), from rest,
without numerical continuation."""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any

import numpy as np
import xarray as xr
from pydantic import Field, model_validator

from .base import Study, Task, TaskResult, Var, register, status_var
from .common import chain_problems, raise_problems, regime_chain, sample_failures, solve_many, theta_grid
from .fields import (AmplitudeModel, Backend, Distinct, NonEmpty, NonNegative, PosInt, Positive, Regimes,
                     StudyConfig, Terms, ThetaRange)


class SaturationConfig(StudyConfig):
    """Settings of the saturation study (defaults: the paper's Figs. "HardeningFig5/SofteningFig5")."""

    regimes: Regimes = ("hardening", "softening")
    C_l1: Annotated[tuple[NonNegative, ...], NonEmpty, Distinct] = (0.01, 0.025, 0.05)
    N: Annotated[tuple[PosInt, ...], NonEmpty, Distinct] = (5, 9, 13, 17, 21, 25, 29, 33, 37, 41, 45, 49)
    Theta_range_hardening: ThetaRange = (0.320, 0.352)
    Theta_range_softening: ThetaRange = (0.300, 0.332)
    n_Theta: Annotated[int, Field(strict=True, ge=2)] = 33
    t_max_periods: Positive = 500.0
    model: AmplitudeModel = "order2"
    terms: Terms = "derived"
    case: dict[str, Any] = Field(default_factory=dict)
    backend: Backend = "fast"

    QUICK = MappingProxyType({"C_l1": [0.025], "N": [9, 21, 41], "n_Theta": 9})

    @model_validator(mode="after")
    def _chains(self) -> SaturationConfig:
        p: list[tuple[str, str]] = []
        for r in self.regimes:
            key = f"Theta_range_{r}"
            p += chain_problems(r, self.case, Thetas=theta_grid(getattr(self, key), self.n_Theta), Theta_field=key)
            for C in self.C_l1:
                p += chain_problems(r, self.case, {"C_l1": ("C_l1", C)})
            for N in self.N:
                p += chain_problems(r, self.case, {"N": ("N", N), "alpha": ("N", min(3, N - 1))})
        raise_problems(p)
        return self


@register
class Saturation(Study[SaturationConfig]):
    name = "saturation"
    title = "Saturation in the number of oscillators: log10 E_c of the disordered oscillator over (Theta, N)"
    Config = SaturationConfig

    def Thetas(self, cfg: SaturationConfig, regime: str) -> np.ndarray:
        return theta_grid(getattr(cfg, f"Theta_range_{regime}"), cfg.n_Theta)

    def layout(self, cfg: SaturationConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        coords = {"regime": np.array(cfg.regimes), "C_l1": np.array(cfg.C_l1, float),
                  "N": np.array(cfg.N), "i_Theta": np.arange(cfg.n_Theta)}
        d = ("regime", "C_l1", "N", "i_Theta")
        return coords, {
            "status": status_var(d),
            "E_c": Var(d, np.float64, {"long_name": "E_c of the disordered oscillator (Eq. E_c)", "units": "1"}),
            "A_abs_site": Var(d, np.float64, {"long_name": "|A| at the disordered oscillator"}),
            "u_amplitude_site": Var(d, np.float64, {"long_name": "u amplitude at the disordered oscillator"}),
        }

    def tasks(self, cfg: SaturationConfig) -> list[Task]:
        out, i = [], 0
        for ir, _ in enumerate(cfg.regimes):
            for ic, _ in enumerate(cfg.C_l1):
                for iN, _ in enumerate(cfg.N):
                    out.append(Task(i, {"regime": (ir, ir + 1), "C_l1": (ic, ic + 1), "N": (iN, iN + 1),
                                        "i_Theta": (0, cfg.n_Theta)}, {}))
                    i += 1
        return out

    def compute(self, cfg: SaturationConfig, task: Task) -> TaskResult:
        regime = cfg.regimes[task.region["regime"][0]]
        C = cfg.C_l1[task.region["C_l1"][0]]
        N = cfg.N[task.region["N"][0]]
        alpha = min(3, N - 1)
        Thetas = self.Thetas(cfg, regime)
        chains = [regime_chain(regime, cfg.case, Theta=float(Th), N=N, C_l1=C, alpha=alpha) for Th in Thetas]
        n0 = chains[0].disordered_site
        t_max = cfg.t_max_periods * 2 * np.pi / float(np.min(Thetas))
        r = solve_many(chains, model=cfg.model, terms=cfg.terms, t_max=t_max, backend=cfg.backend)
        sh = (1, 1, 1, len(chains))
        return TaskResult({"status": r["status"].reshape(sh), "E_c": r["E_c"][:, n0].reshape(sh),
                           "A_abs_site": np.abs(r["A"][:, n0]).reshape(sh),
                           "u_amplitude_site": r["u_amplitude"][:, n0].reshape(sh)},
                          sample_failures(r.failures, lambda k: f"{regime}/C_l1={C:g}/N={N}/Theta={Thetas[k]:.6g}"))

    def finalize(self, ds: xr.Dataset, cfg: SaturationConfig) -> xr.Dataset:
        th = np.array([self.Thetas(cfg, r) for r in cfg.regimes])
        ds = ds.assign_coords(Theta=(("regime", "i_Theta"), th, {"long_name": "Omega / omega0"}))
        ds["log10_E_c"] = xr.apply_ufunc(np.log10, ds["E_c"]).assign_attrs(
            long_name="log10 E_c of the disordered oscillator")
        return ds
