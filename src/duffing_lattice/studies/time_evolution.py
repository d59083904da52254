"""Space-time evolution of |A_n(t)| from Eq. "soliton" (Fig. "Timeevo"): softening at Theta =
0.322 (converged), 0.324 (non-convergent periodic) and 0.326 (non-convergent chaotic), with the
amplitude profiles after the transient."""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any

import numpy as np
from pydantic import Field, Strict, model_validator

from ..defaults import LATE_FRACTION
from ..solvers.run import simulate
from ..status import Status
from ..solvers.results import observable_attrs
from .base import Study, Task, TaskResult, Var, register, status_var
from .common import chain_problems, raise_problems, regime_chain
from .fields import AmplitudeModel, Distinct, NonEmpty, Positive, Regime, StudyConfig, Terms


class TimeEvolutionConfig(StudyConfig):
    """Settings of the time-evolution study (defaults: the paper's Fig. "Timeevo")."""

    regime: Regime = "softening"
    Thetas: Annotated[tuple[Positive, ...], NonEmpty, Distinct] = (0.322, 0.324, 0.326)
    t_max: Positive = 20000.0
    n_times: Annotated[int, Field(strict=True, ge=16)] = 2000
    #: The last fraction of the run whose min / max |A_n| is stored.
    late_fraction: Annotated[float, Strict(), Field(gt=0.0, le=1.0)] = LATE_FRACTION
    model: AmplitudeModel = "order2"
    terms: Terms = "derived"
    case: dict[str, Any] = Field(default_factory=dict)

    QUICK = MappingProxyType({"t_max": 12000.0, "n_times": 600})

    @model_validator(mode="after")
    def _chains(self) -> TimeEvolutionConfig:
        raise_problems(chain_problems(self.regime, self.case, Thetas=self.Thetas, Theta_field="Thetas"))
        return self


@register
class TimeEvolution(Study[TimeEvolutionConfig]):
    name = "time-evolution"
    title = "Space-time evolution of |A_n(t)|: converged, periodic and irregular responses (softening)"
    Config = TimeEvolutionConfig

    def layout(self, cfg: TimeEvolutionConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        N = regime_chain(cfg.regime, cfg.case).N
        coords = {"Theta": np.array(cfg.Thetas, float), "time": np.linspace(0.0, cfg.t_max, cfg.n_times),
                  "site": np.arange(N)}
        return coords, {
            "status": status_var(("Theta",)),
            "A_abs": Var(("Theta", "time", "site"), np.float64, {"long_name": "|A_n(t)|", "units": "1"}),
            "late_min": Var(("Theta", "site"), np.float64, {"long_name": "min over the late window of |A_n|"}),
            "late_max": Var(("Theta", "site"), np.float64, {"long_name": "max over the late window of |A_n|"}),
            "final_A_abs": Var(("Theta", "site"), np.float64, observable_attrs("A_abs", long_name="|A_n| at t_max")),
        }

    def tasks(self, cfg: TimeEvolutionConfig) -> list[Task]:
        return [Task(i, {"Theta": (i, i + 1)}, {}) for i in range(len(cfg.Thetas))]

    def compute(self, cfg: TimeEvolutionConfig, task: Task) -> TaskResult:
        Th = cfg.Thetas[task.region["Theta"][0]]
        chain = regime_chain(cfg.regime, cfg.case, Theta=Th)
        T = 2 * np.pi / Th
        periods = cfg.t_max / T
        # Store the history on a fine grid, then pick the requested times from it.
        spp = max(4, int(np.ceil(8 * cfg.n_times / periods)))
        # The whole history is stored from t = 0: no discarded window (which simulate would
        # otherwise check against the lattice's default of 200 periods).
        r = simulate(chain, cfg.model, periods=periods, discard=0, samples_per_period=spp, terms=cfg.terms)
        status = Status.parse(r.status)
        A = np.abs(np.asarray(r.A))
        t = np.asarray(r.t)
        times = np.linspace(0.0, cfg.t_max, cfg.n_times)
        idx = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
        late = A[int((1 - cfg.late_fraction) * len(A)):]
        failures = {f"Theta={Th:g}": f"{status}: {r.message}"} if status is Status.FAILED else {}
        return TaskResult({"status": np.array([int(status)], np.int8), "A_abs": A[idx][None],
                           "late_min": late.min(axis=0)[None], "late_max": late.max(axis=0)[None],
                           "final_A_abs": A[-1][None]}, failures)
