"""Monte Carlo robustness (Figs. "PerturbedHardening", "PerturbedSoftening", Table
"tab:acceptance_rates").

Eq. "incertezas": rho(n) = rho_nominal + delta rho_nominal U(n), U uniform on [-1, 1], drawn
independently per site for the damping zeta_n, the linear stiffness (natural frequency, acting
through mu(n)) and the forcing K_n, all at once. delta is read as a relative variation
(model notes). Each sample draws from ``SeedSequence(seed, spawn_key=(regime, delta, sample))``;
the same draws serve both order-2 variants (``terms``), so they are compared pairwise.

Stored raw per sample: status, |A_n|, u amplitude (Eq. "solu_1DOF"), E_c, end time, nfev; and,
one task per (terms, regime), the nominal chain and the impurity-free one. ``finalize`` solves
nothing: it derives everything else from the store: REF (the nominal maximum |A|), the soliton
classification with the paper's rules (analysis/localization.py) and with the open variants,
acceptance rates with Clopper-Pearson 95 % intervals, mean / SD profiles over the accepted samples
and their RSD.
"""

from __future__ import annotations

import warnings
from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
import xarray as xr
from pydantic import Field, Strict, model_validator

from ..analysis.localization import SolitonRule, classify_soliton
from ..analysis.statistics import clopper_pearson, rsd
from ..params import Chain
from ..status import Status
from .base import Study, Task, TaskResult, Var, chunks, register, sample_rng, status_var
from .common import REGIMES, chain_problems, raise_problems, regime_chain, sample_failures, solve_many
from .fields import (AmplitudeModel, Backend, Distinct, NonEmpty, NonNegInt, PosInt, Positive, Regimes, StudyConfig,
                     Terms)

RULE_VARIANTS = {
    "literal": SolitonRule(),
    "ends_are_peaks": SolitonRule(ends_are_peaks=True),
    "subtract_reference": SolitonRule(subtract_reference=True),
    "prominence_0.05": SolitonRule(prominence=0.05),
}

#: A relative variation: 1 + delta U must stay positive for damping, stiffness and forcing.
Delta = Annotated[float, Strict(), Field(ge=0.0, lt=1.0)]


class RobustnessConfig(StudyConfig):
    """Settings of the robustness study (defaults: the paper's Table "tab:acceptance_rates")."""

    regimes: Regimes = ("hardening", "softening")
    Theta_hardening: Positive = 0.336
    Theta_softening: Positive = 0.312
    deltas: Annotated[tuple[Delta, ...], NonEmpty, Distinct] = (0.01, 0.025, 0.05, 0.10)
    samples: PosInt = 1000
    seed: NonNegInt = 20261214
    model: AmplitudeModel = "order2"
    terms: Annotated[tuple[Terms, ...], NonEmpty, Distinct] = ("derived", "paper")
    stiffness_law: Literal["total", "disorder"] = "total"
    t_max_periods: Positive = 500.0
    chunk: PosInt = 250
    case: dict[str, Any] = Field(default_factory=dict)
    backend: Backend = "fast"

    QUICK = MappingProxyType({"samples": 12, "chunk": 6, "terms": ["derived"]})

    @model_validator(mode="after")
    def _chains(self) -> RobustnessConfig:
        p: list[tuple[str, str]] = []
        for r in self.regimes:
            p += chain_problems(r, self.case, {"Theta": (f"Theta_{r}", getattr(self, f"Theta_{r}"))})
        raise_problems(p)
        return self


def perturbed_chain(nominal: Chain, delta: float, rng: np.random.Generator, stiffness_law: str = "total") -> Chain:
    """One sample of Eq. "incertezas" applied to damping, stiffness and forcing at once.

    ``stiffness_law="total"``: k_n = k_nominal(n) (1 + delta U) with k_nominal/m = omega0^2 + f(n), so
    mu(n) -> mu(n) + delta U (1/eps + mu(n)). ``"disorder"``: only the disorder function varies,
    f(n) -> f(n) (1 + delta U).
    """
    N = nominal.N
    U_zeta, U_k, U_F = rng.uniform(-1.0, 1.0, (3, N))
    zeta = nominal.zeta_eps * (1.0 + delta * U_zeta)
    if stiffness_law == "total":
        mu = nominal.mu + delta * U_k * (1.0 / nominal.eps + nominal.mu)
    else:
        mu = nominal.mu * (1.0 + delta * U_k)
    K = nominal.K * (1.0 + delta * U_F)
    return nominal.replace(zeta_eps=zeta, mu=mu, K=K)


@register
class Robustness(Study[RobustnessConfig]):
    name = "robustness"
    title = "Monte Carlo robustness of the soliton to parameter uncertainty (Eq. incertezas)"
    Config = RobustnessConfig

    def nominal(self, cfg: RobustnessConfig, regime: str) -> Chain:
        return regime_chain(regime, cfg.case, Theta=getattr(cfg, f"Theta_{regime}"))

    def t_max(self, cfg: RobustnessConfig, nominal: Chain) -> float:
        return cfg.t_max_periods * 2 * np.pi / nominal.Theta

    def layout(self, cfg: RobustnessConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        N = self.nominal(cfg, cfg.regimes[0]).N
        coords = {"terms": np.array(cfg.terms), "regime": np.array(cfg.regimes),
                  "delta": np.array(cfg.deltas, dtype=float), "sample": np.arange(cfg.samples),
                  "site": np.arange(N)}
        d = ("terms", "regime", "delta", "sample")
        r = ("terms", "regime")
        variables = {
            "status": status_var(d),
            "A_abs": Var(d + ("site",), np.float64, {"long_name": "|A_n| at the end of the run", "units": "1"}),
            "u_amplitude": Var(d + ("site",), np.float64, {"long_name": "reconstructed max_t |u_n|", "units": "1"}),
            "E_c": Var(d + ("site",), np.float64, {"long_name": "kinetic energy over one period (Eq. E_c)", "units": "1"}),
            "t_end": Var(d, np.float64, {"long_name": "time reached", "units": "1 (t = omega0 t_f)"}),
            "nfev": Var(d, np.int64, {"long_name": "right-hand-side evaluations"}),
            # The nominal chain (REF) and the impurity-free one (the paper's "reference pattern").
            "reference_status": status_var(r),
            "reference_A_abs": Var(r + ("site",), np.float64, {"long_name": "|A_n| without uncertainty", "units": "1"}),
            "reference_u_amplitude": Var(r + ("site",), np.float64,
                                         {"long_name": "u amplitude without uncertainty", "units": "1"}),
            "clean_status": status_var(r),
            "clean_A_abs": Var(r + ("site",), np.float64,
                               {"long_name": "|A_n| of the impurity-free chain (reference pattern)", "units": "1"}),
        }
        return coords, variables

    SAMPLE_VARS = ("status", "A_abs", "u_amplitude", "E_c", "t_end", "nfev")
    REFERENCE_VARS = ("reference_status", "reference_A_abs", "reference_u_amplitude", "clean_status", "clean_A_abs")

    def tasks(self, cfg: RobustnessConfig) -> list[Task]:
        out = []
        i = 0
        for it, _ in enumerate(cfg.terms):
            for ir, _ in enumerate(cfg.regimes):
                for idl, _ in enumerate(cfg.deltas):
                    for s0, s1 in chunks(cfg.samples, cfg.chunk):
                        out.append(Task(i, {"terms": (it, it + 1), "regime": (ir, ir + 1), "delta": (idl, idl + 1),
                                            "sample": (s0, s1)}, {"kind": "samples"}, self.SAMPLE_VARS))
                        i += 1
        # The references: a task each, stored and resumed like the samples (finalize only reads).
        for it, _ in enumerate(cfg.terms):
            for ir, _ in enumerate(cfg.regimes):
                out.append(Task(i, {"terms": (it, it + 1), "regime": (ir, ir + 1)}, {"kind": "reference"},
                                self.REFERENCE_VARS))
                i += 1
        return out

    def compute(self, cfg: RobustnessConfig, task: Task) -> TaskResult:
        it, ir = task.region["terms"][0], task.region["regime"][0]
        regime, terms = cfg.regimes[ir], cfg.terms[it]
        nominal = self.nominal(cfg, regime)
        if task.payload["kind"] == "reference":
            r = solve_many([nominal, nominal.replace(mu=0.0)], model=cfg.model, terms=terms,
                           t_max=self.t_max(cfg, nominal), backend=cfg.backend)
            return TaskResult({"reference_status": r["status"][:1].reshape(1, 1),
                               "reference_A_abs": np.abs(r["A"][0]).reshape(1, 1, -1),
                               "reference_u_amplitude": r["u_amplitude"][0].reshape(1, 1, -1),
                               "clean_status": r["status"][1:].reshape(1, 1),
                               "clean_A_abs": np.abs(r["A"][1]).reshape(1, 1, -1)},
                              sample_failures(r.failures, lambda i: f"{terms}/{regime}/"
                                              + ("reference" if i == 0 else "clean")))
        idl = task.region["delta"][0]
        delta = cfg.deltas[idl]
        s0, s1 = task.region["sample"]
        # The regime and delta indices come from the config order, not the task split.
        chains = [perturbed_chain(nominal, delta, sample_rng(cfg.seed, REGIMES.index(regime), idl, s),
                                  cfg.stiffness_law) for s in range(s0, s1)]
        r = solve_many(chains, model=cfg.model, terms=terms, t_max=self.t_max(cfg, nominal), backend=cfg.backend)
        sh = (1, 1, 1, s1 - s0)
        return TaskResult({"status": r["status"].reshape(sh), "A_abs": np.abs(r["A"]).reshape(sh + (-1,)),
                           "u_amplitude": r["u_amplitude"].reshape(sh + (-1,)), "E_c": r["E_c"].reshape(sh + (-1,)),
                           "t_end": r["t_end"].reshape(sh), "nfev": r["nfev"].reshape(sh)},
                          sample_failures(r.failures, lambda i: f"{terms}/{regime}/delta={delta:g}/sample={s0 + i}"))

    def finalize(self, ds: xr.Dataset, cfg: RobustnessConfig) -> xr.Dataset:
        clean_A = ds["clean_A_abs"].values
        ds["REF"] = ds["reference_A_abs"].max("site", skipna=True).assign_attrs(
            long_name="max |A| without uncertainty")
        shape = ds["status"].shape
        variants = list(RULE_VARIANTS)
        soliton = np.zeros((len(variants),) + shape, bool)
        peak = np.full(shape, np.nan)
        ratio = np.full(shape, np.nan)
        A = ds["A_abs"].values
        conv = ds["status"].values == int(Status.CONVERGED)
        REFs = ds["REF"].values
        for idx in np.ndindex(shape):
            REF = float(REFs[idx[0], idx[1]])
            ref = clean_A[idx[0], idx[1]]
            for iv, v in enumerate(variants):
                c = classify_soliton(A[idx], bool(conv[idx]), REF, RULE_VARIANTS[v], reference=ref)
                soliton[(iv,) + idx] = c.soliton
                if iv == 0:
                    peak[idx], ratio[idx] = c.peak, c.ratio
        ds = ds.assign_coords(rule=np.array(variants))
        ds["soliton"] = (("rule",) + ds["status"].dims, soliton,
                         {"long_name": "soliton preserved (converged, peak in band, second peak ratio)"})
        ds["peak"] = (ds["status"].dims, peak, {"long_name": "max_n |A_n|"})
        ds["peak_ratio"] = (ds["status"].dims, ratio, {"long_name": "second-highest / highest peak of |A_n|"})
        n = ds.sizes["sample"]
        k = soliton.sum(axis=-1)
        lo = np.vectorize(lambda kk: clopper_pearson(int(kk), n)[0])(k)
        hi = np.vectorize(lambda kk: clopper_pearson(int(kk), n)[1])(k)
        dims = ("rule", "terms", "regime", "delta")
        ds["accepted"] = (dims, k, {"long_name": "samples classified as solitons"})
        ds["acceptance_rate"] = (dims, k / n, {"long_name": "acceptance rate", "units": "1"})
        ds["acceptance_ci_low"] = (dims, lo, {"long_name": "Clopper-Pearson 95 % lower bound"})
        ds["acceptance_ci_high"] = (dims, hi, {"long_name": "Clopper-Pearson 95 % upper bound"})
        ds["converged_fraction"] = (("terms", "regime", "delta"), conv.mean(axis=-1),
                                    {"long_name": "fraction of samples that met the steady-state criterion", "units": "1"})
        # Mean / SD profiles and RSD over the accepted samples (literal rule).
        accepted = ds["soliton"].sel(rule="literal", drop=True)
        for name, src in (("u", ds["u_amplitude"]), ("a", 2.0 * ds["A_abs"])):
            x = src.where(accepted)
            with warnings.catch_warnings():
                # A cell without accepted samples (or with one) has no mean (no SD): NaN, as stored.
                warnings.filterwarnings("ignore", "Mean of empty slice", RuntimeWarning)
                warnings.filterwarnings("ignore", "Degrees of freedom <= 0", RuntimeWarning)
                mean = x.mean("sample", skipna=True)
                sd = x.std("sample", ddof=1, skipna=True)
            ds[f"mean_{name}"] = mean.assign_attrs(long_name=f"mean {name} amplitude over accepted samples")
            ds[f"sd_{name}"] = sd.assign_attrs(long_name=f"SD of the {name} amplitude over accepted samples")
            ds[f"rsd_{name}"] = (mean.dims, rsd(np.moveaxis(x.values, 3, 0), axis=0),
                                 {"long_name": f"RSD of the {name} amplitude"})
        return ds
