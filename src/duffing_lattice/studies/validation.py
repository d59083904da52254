"""First- vs second-order predictions against the full lattice (Figs. "ValidationHardening",
"ValidationSoftening", the RMSE comparison) and the space-time validation of the appendix (Fig.
"validação_soliton_num": the order-2 solution continued in Theta against lattice points)."""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any

import numpy as np
import xarray as xr
from pydantic import Field, model_validator

from ..analysis.validation import rmse, validate_chain
from ..defaults import DISCARD, PERIODS, SAMPLES_PER_PERIOD
from ..solvers.run import simulate
from ..status import Status
from .base import Study, Task, TaskResult, Var, register, status_var
from .common import chain_problems, raise_problems, regime_chain, sample_failures, theta_grid, time_domain_sweep
from .fields import (Distinct, Method, NonEmpty, NonNegInt, PosInt, Positive, Regime, Regimes, StudyConfig, Terms,
                     ThetaRange)


class ValidationConfig(StudyConfig):
    """Settings of the validation study (defaults: the paper's Figs. "ValidationHardening/Softening")."""

    regimes: Regimes = ("hardening", "softening")
    #: Base acceleration amplitudes, m/s^2.
    F: Annotated[tuple[Positive, ...], NonEmpty, Distinct] = (350.0, 700.0, 1050.0)
    #: Integrator of the lattice runs: DOP853 on the compiled path (80.6 s -> 6.6 s for the whole
    #: study here); "LSODA" is the paper's, on scipy. At rtol 1e-6 both are within 1.5e-5 to 6.3e-5
    #: of DOP853 at rtol 1e-11 (max|u_n|, three profiles) and the RMSE table agrees to 3e-5.
    lattice_method: Method = "DOP853"
    periods: PosInt = PERIODS
    discard: NonNegInt = DISCARD
    samples_per_period: Annotated[int, Field(strict=True, ge=4)] = SAMPLES_PER_PERIOD
    terms: Terms = "derived"
    surface_regime: Regime = "hardening"
    surface_Theta_range: ThetaRange = (0.325, 0.345)
    surface_n_Theta: Annotated[int, Field(strict=True, ge=2)] = 21
    surface_lattice_every: PosInt = 4
    case: dict[str, Any] = Field(default_factory=dict)

    QUICK = MappingProxyType({"F": [350.0, 700.0], "periods": 300, "discard": 150,
                              "samples_per_period": 200, "surface_n_Theta": 5, "surface_lattice_every": 4,
                              "regimes": ["hardening", "softening"]})

    @model_validator(mode="after")
    def _rules(self) -> ValidationConfig:
        p: list[tuple[str, str]] = []
        if not self.discard < self.periods:
            p.append(("discard", f"must satisfy 0 <= discard < periods, got {self.discard} >= {self.periods}"))
        for r in self.regimes:
            for F in self.F:
                p += chain_problems(r, self.case, {"F": ("F", F)})
        p += chain_problems(self.surface_regime, self.case,
                            Thetas=theta_grid(self.surface_Theta_range, self.surface_n_Theta),
                            Theta_field="surface_Theta_range", Thetas_set_Theta=False)
        raise_problems(p)
        return self


@register
class Validation(Study[ValidationConfig]):
    name = "validation"
    title = "Order 1 vs order 2 against the full lattice from rest: profiles and RMSE"
    Config = ValidationConfig

    PROFILE_VARS = ("lattice_status", "order1_status", "order2_status", "lattice_u", "lattice_a", "order1_u",
                    "order2_u", "order1_a", "order2_a")

    def surface_Thetas(self, cfg: ValidationConfig) -> np.ndarray:
        return theta_grid(cfg.surface_Theta_range, cfg.surface_n_Theta)

    def layout(self, cfg: ValidationConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        N = regime_chain(cfg.regimes[0], cfg.case).N
        coords = {"regime": np.array(cfg.regimes), "F": np.array(cfg.F, float), "site": np.arange(N),
                  "surface_Theta": self.surface_Thetas(cfg)}
        d = ("regime", "F")
        return coords, {
            "lattice_status": status_var(d),
            "order1_status": status_var(d),
            "order2_status": status_var(d),
            "lattice_u": Var(d + ("site",), np.float64, {"long_name": "lattice max|u_n| over the retained window"}),
            "lattice_a": Var(d + ("site",), np.float64, {"long_name": "lattice amplitude of u_n at 3 Theta"}),
            "order1_u": Var(d + ("site",), np.float64, {"long_name": "order-1 reconstructed u amplitude"}),
            "order2_u": Var(d + ("site",), np.float64, {"long_name": "order-2 reconstructed u amplitude"}),
            "order1_a": Var(d + ("site",), np.float64, {"long_name": "order-1 a = 2|A_n|"}),
            "order2_a": Var(d + ("site",), np.float64, {"long_name": "order-2 a = 2|A_n|"}),
            "surface_order2_u": Var(("surface_Theta", "site"), np.float64,
                                    {"long_name": "order-2 u amplitude, continued in Theta"}),
            "surface_order2_status": status_var(("surface_Theta",)),
            "surface_lattice_u": Var(("surface_Theta", "site"), np.float64,
                                     {"long_name": "lattice max|u_n| from rest (every k-th Theta, else NaN)"}),
        }

    def tasks(self, cfg: ValidationConfig) -> list[Task]:
        out, i = [], 0
        for ir, _ in enumerate(cfg.regimes):
            for iF, _ in enumerate(cfg.F):
                out.append(Task(i, {"regime": (ir, ir + 1), "F": (iF, iF + 1)}, {"kind": "profile"},
                                self.PROFILE_VARS))
                i += 1
        n = cfg.surface_n_Theta
        out.append(Task(i, {"surface_Theta": (0, n)}, {"kind": "surface"},
                        ("surface_order2_u", "surface_order2_status")))
        i += 1
        for j in range(0, n, cfg.surface_lattice_every):
            out.append(Task(i, {"surface_Theta": (j, j + 1)}, {"kind": "surface_lattice"}, ("surface_lattice_u",)))
            i += 1
        return out

    def compute(self, cfg: ValidationConfig, task: Task) -> TaskResult:
        kind = task.payload["kind"]
        if kind == "profile":
            regime = cfg.regimes[task.region["regime"][0]]
            F = cfg.F[task.region["F"][0]]
            chain = regime_chain(regime, cfg.case, F=F)
            v = validate_chain(chain, lattice_method=cfg.lattice_method, periods=cfg.periods,
                               discard=cfg.discard, samples_per_period=cfg.samples_per_period, terms=cfg.terms)
            sh = (1, 1)
            lattice_status = Status.parse(v.lattice.status)
            out = {"lattice_status": np.array([int(lattice_status)], np.int8).reshape(sh),
                   "lattice_u": np.asarray(v.lattice.max_abs_u).reshape(sh + (-1,)),
                   "lattice_a": np.abs(v.lattice.harmonics[3]).reshape(sh + (-1,))}
            failures: dict[str, str] = {}
            if lattice_status is Status.FAILED:
                failures[f"{regime}/F={F:g}/lattice"] = f"{lattice_status}: {v.lattice.message}"
            for m, r in (("order1", v.order1), ("order2", v.order2)):
                status = Status.parse(r.status)
                if status is Status.FAILED:
                    failures[f"{regime}/F={F:g}/{m}"] = f"{status}: {r.message}"
                out[f"{m}_status"] = np.array([int(status)], np.int8).reshape(sh)
                out[f"{m}_u"] = r.u_amplitude.reshape(sh + (-1,))
                out[f"{m}_a"] = (2 * r.A_abs).reshape(sh + (-1,))
            return TaskResult(out, failures)
        Thetas = self.surface_Thetas(cfg)
        s, e = task.region["surface_Theta"]
        if kind == "surface":
            chains = [regime_chain(cfg.surface_regime, cfg.case, Theta=float(t)) for t in Thetas]
            sw = time_domain_sweep(chains, terms=cfg.terms)
            return TaskResult({"surface_order2_u": sw["u_amplitude"], "surface_order2_status": sw["status"]},
                              sample_failures(sw.failures, lambda k: f"surface/Theta={Thetas[k]:.6g}"))
        chain = regime_chain(cfg.surface_regime, cfg.case, Theta=float(Thetas[s]))
        lat = simulate(chain, "lattice", method=cfg.lattice_method, periods=cfg.periods, discard=cfg.discard,
                       samples_per_period=cfg.samples_per_period)
        return TaskResult({"surface_lattice_u": np.asarray(lat.max_abs_u)[None]})

    def finalize(self, ds: xr.Dataset, cfg: ValidationConfig) -> xr.Dataset:
        # analysis.validation.rmse over the sites, for every (regime, F)
        r1 = xr.apply_ufunc(rmse, ds.order1_u, ds.lattice_u, input_core_dims=[["site"], ["site"]], vectorize=True)
        r2 = xr.apply_ufunc(rmse, ds.order2_u, ds.lattice_u, input_core_dims=[["site"], ["site"]], vectorize=True)
        ds["rmse_eps"] = r1.assign_attrs(long_name="RMSE of the order-1 u amplitude against the lattice")
        ds["rmse_eps2"] = r2.assign_attrs(long_name="RMSE of the order-2 u amplitude against the lattice")
        return ds
