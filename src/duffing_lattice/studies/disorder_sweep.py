"""Soliton nucleation against disorder and frequency with numerical continuation (Fig.
"Prova_de_soliton" and its positive-disorder twin, Fig. "prova_de_solitonIMPpos").

Panels (a, c): Theta fixed at the regime's value, the disorder f(20)/omega0^2 varied; panels
(b, d): the disorder fixed, Theta varied. Each sweep runs up and down, every point starting from
its neighbour's state. Points that do not meet the steady-state criterion are the paper's gray
region.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
import xarray as xr
from pydantic import Field, model_validator

from ..errors import ParameterError
from ..solvers.results import observable_attrs
from .base import Study, Task, TaskResult, Var, register, status_var
from .common import (chain_problems, raise_problems, regime_chain, sample_failures, theta_grid,
                     time_domain_sweeps)
from .fields import (AmplitudeModel, Backend, Distinct, Float, NonEmpty, Positive, Regimes, StudyConfig, Terms,
                     ThetaRange)

POLARITIES = ("negative", "positive")
PANELS = ("disorder", "Theta")
DIRECTIONS = ("up", "down")

Polarity = Literal["negative", "positive"]
GridSize = Annotated[int, Field(strict=True, ge=2)]


class DisorderSweepConfig(StudyConfig):
    """Settings of the disorder-sweep study (defaults: the paper's Fig. "Prova_de_soliton")."""

    regimes: Regimes = ("hardening", "softening")
    polarities: Annotated[tuple[Polarity, ...], NonEmpty, Distinct] = ("negative", "positive")
    Theta_hardening: Positive = 0.336
    Theta_softening: Positive = 0.312
    #: f(20)/omega0^2 of the Theta panels; its sign is set by the polarity.
    disorder: Float = -0.05
    #: |f(20)|/omega0^2 range of the disorder panels.
    disorder_max: Positive = 0.10
    n_disorder: GridSize = 41
    Theta_range_hardening: ThetaRange = (0.320, 0.352)
    Theta_range_softening: ThetaRange = (0.300, 0.332)
    n_Theta: GridSize = 41
    t_max_periods: Positive = 500.0
    model: AmplitudeModel = "order2"
    terms: Terms = "derived"
    case: dict[str, Any] = Field(default_factory=dict)
    backend: Backend = "fast"

    QUICK = MappingProxyType({"n_disorder": 11, "n_Theta": 21, "polarities": ["negative"]})

    @model_validator(mode="after")
    def _chains(self) -> DisorderSweepConfig:
        p: list[tuple[str, str]] = []
        for r in self.regimes:
            key = f"Theta_range_{r}"
            p += chain_problems(r, self.case, {"Theta": (f"Theta_{r}", getattr(self, f"Theta_{r}"))},
                                Thetas=theta_grid(getattr(self, key), self.n_Theta), Theta_field=key,
                                sets={"disorder": "disorder / disorder_max"})
        if not p:
            # the sweep's extreme disorders, as compute builds them: every site's stiffness must
            # stay > 0 for the amplitude equations (Chain.check_amplitude_stiffness)
            for r in self.regimes:
                for pol in self.polarities:
                    sgn = -1.0 if pol == "negative" else 1.0
                    for name, d in (("disorder_max", sgn * self.disorder_max), ("disorder", sgn * abs(self.disorder))):
                        try:
                            regime_chain(r, self.case, Theta=getattr(self, f"Theta_{r}"),
                                         disorder=d).check_amplitude_stiffness()
                        except ParameterError as exc:
                            p += [(name, f"{m} ({r}, {pol} polarity)") for _, m in exc.problems]
        raise_problems(p)
        return self


@register
class DisorderSweep(Study[DisorderSweepConfig]):
    name = "disorder-sweep"
    title = "Soliton nucleation against disorder and frequency, numerical continuation"
    Config = DisorderSweepConfig

    def values(self, cfg: DisorderSweepConfig, regime: str, polarity: str, panel: str) -> np.ndarray:
        sgn = -1.0 if polarity == "negative" else 1.0
        if panel == "disorder":
            return sgn * np.linspace(0.0, cfg.disorder_max, cfg.n_disorder)
        return theta_grid(getattr(cfg, f"Theta_range_{regime}"), cfg.n_Theta)

    def layout(self, cfg: DisorderSweepConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        N = regime_chain(cfg.regimes[0], cfg.case).N
        coords = {"regime": np.array(cfg.regimes), "polarity": np.array(cfg.polarities),
                  "direction": np.array(DIRECTIONS), "i_disorder": np.arange(cfg.n_disorder),
                  "i_Theta": np.arange(cfg.n_Theta), "site": np.arange(N)}
        v = {}
        for panel, idim in (("disorder", "i_disorder"), ("Theta", "i_Theta")):
            d = ("regime", "polarity", "direction", idim)
            v[f"{panel}_sweep_status"] = status_var(d)
            v[f"{panel}_sweep_A_abs"] = Var(d + ("site",), np.float64, observable_attrs("A_abs", long_name="|A_n| at the point of the sweep"))
            v[f"{panel}_sweep_u_amplitude"] = Var(d + ("site",), np.float64, observable_attrs("u_amplitude"))
            v[f"{panel}_sweep_E_c"] = Var(d + ("site",), np.float64, observable_attrs("E_c"))
        return coords, v

    def tasks(self, cfg: DisorderSweepConfig) -> list[Task]:
        out, i = [], 0
        for ir, _ in enumerate(cfg.regimes):
            for ip, _ in enumerate(cfg.polarities):
                for panel, idim, n in (("disorder", "i_disorder", cfg.n_disorder), ("Theta", "i_Theta", cfg.n_Theta)):
                    # both directions in one task: the up and the down sweep are one batch per point
                    out.append(Task(i, {"regime": (ir, ir + 1), "polarity": (ip, ip + 1),
                                        "direction": (0, len(DIRECTIONS)), idim: (0, n)}, {"panel": panel},
                                    tuple(f"{panel}_sweep_{q}" for q in ("status", "A_abs", "u_amplitude", "E_c"))))
                    i += 1
        return out

    def compute(self, cfg: DisorderSweepConfig, task: Task) -> TaskResult:
        regime = cfg.regimes[task.region["regime"][0]]
        polarity = cfg.polarities[task.region["polarity"][0]]
        panel = task.payload["panel"]
        vals = self.values(cfg, regime, polarity, panel)
        sgn = -1.0 if polarity == "negative" else 1.0
        orders, branches, t_maxs = [], [], []
        for direction in DIRECTIONS:
            order = np.arange(len(vals)) if direction == "up" else np.arange(len(vals))[::-1]
            chains = []
            for j in order:
                if panel == "disorder":
                    chains.append(regime_chain(regime, cfg.case, Theta=getattr(cfg, f"Theta_{regime}"),
                                               disorder=float(vals[j])))
                else:
                    chains.append(regime_chain(regime, cfg.case, Theta=float(vals[j]),
                                               disorder=sgn * abs(cfg.disorder)))
            orders.append(order)
            branches.append(chains)
            t_maxs.append(cfg.t_max_periods * 2 * np.pi / chains[0].Theta)   # periods of the sweep's first point
        runs = time_domain_sweeps(branches, model=cfg.model, terms=cfg.terms, t_max=t_maxs, backend=cfg.backend)
        sh = (1, 1, 1, len(vals))
        parts: dict[str, list[np.ndarray]] = {q: [] for q in ("status", "A_abs", "u_amplitude", "E_c")}
        failures: dict[str, str] = {}
        for direction, order, r in zip(DIRECTIONS, orders, runs, strict=True):
            inv = np.argsort(order)  # store in grid order
            parts["status"].append(r["status"][inv].reshape(sh))
            parts["A_abs"].append(np.abs(r["A"])[inv].reshape(sh + (-1,)))
            parts["u_amplitude"].append(r["u_amplitude"][inv].reshape(sh + (-1,)))
            parts["E_c"].append(r["E_c"][inv].reshape(sh + (-1,)))
            failures.update(sample_failures(r.failures, lambda k, d=direction, o=order:
                                            f"{regime}/{polarity}/{panel}/{d}/point={int(o[k])}"))
        return TaskResult({f"{panel}_sweep_{q}": np.concatenate(v, axis=2) for q, v in parts.items()}, failures)

    def finalize(self, ds: xr.Dataset, cfg: DisorderSweepConfig) -> xr.Dataset:
        dis = np.array([self.values(cfg, "hardening", p, "disorder") for p in cfg.polarities])
        th = np.array([self.values(cfg, r, "negative", "Theta") for r in cfg.regimes])
        ds = ds.assign_coords(disorder=(("polarity", "i_disorder"), dis, {"long_name": "f(20) / omega0^2"}),
                              Theta=(("regime", "i_Theta"), th, {"long_name": "Omega / omega0"}))
        return ds
