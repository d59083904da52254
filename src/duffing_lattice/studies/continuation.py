"""Whole branches without time stepping: pseudo-arclength continuation in Theta of the order-2
steady states, with stability, folds and Hopf points (solvers/continuation.py).

Cases: the isolated oscillator through its folds (compared with the polynomial roots of
analysis/one_dof.py) and the chain's branches of both regimes, started from the time-domain
state from rest at each end of the interval (localized and extended branches), to be overlaid on
the time-domain ``disorder-sweep`` results.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from ..analysis.one_dof import frequency_response
from ..cases import preset
from ..solvers.continuation import continuation
from ..status import Status
from .base import Study, Task, TaskResult, Var, register, status_var
from .common import chain_problems, raise_problems, regime_chain
from .fields import AmplitudeModel, Distinct, NonEmpty, Positive, StudyConfig, Terms, ThetaRange

#: Stored codes of the special points, keyed by the solver's ``SpecialPoint.kind``.
SPECIAL_KINDS = {"fold": 0, "hopf": 1, "bp": 2}
MAX_SPECIAL = 32

Case = Literal["one-dof-hardening", "chain-hardening-up", "chain-hardening-down", "chain-softening-up",
               "chain-softening-down"]


class ContinuationConfig(StudyConfig):
    """Settings of the continuation study."""

    cases: Annotated[tuple[Case, ...], NonEmpty, Distinct] = (
        "one-dof-hardening", "chain-hardening-up", "chain-hardening-down", "chain-softening-up",
        "chain-softening-down")
    one_dof_Theta: ThetaRange = (0.338, 0.345)
    Theta_range_hardening: ThetaRange = (0.320, 0.352)
    Theta_range_softening: ThetaRange = (0.300, 0.332)
    max_points: Annotated[int, Field(strict=True, ge=2)] = 2000
    ds: Positive = 0.0005
    model: AmplitudeModel = "order2"
    terms: Terms = "derived"
    case: dict[str, object] = Field(default_factory=dict)

    QUICK = MappingProxyType({"max_points": 800, "cases": ["one-dof-hardening", "chain-hardening-up",
                                                           "chain-softening-down"]})

    @model_validator(mode="after")
    def _chains(self) -> ContinuationConfig:
        p: list[tuple[str, str]] = []
        for r in ("hardening", "softening"):
            if any(c.startswith(f"chain-{r}") for c in self.cases):
                key = f"Theta_range_{r}"
                p += chain_problems(r, self.case, Thetas=getattr(self, key), Theta_field=key)
        raise_problems(p)
        return self


@register
class Continuation(Study[ContinuationConfig]):
    name = "continuation"
    title = "Pseudo-arclength continuation in Theta: stable and unstable branches, folds and Hopf points"
    Config = ContinuationConfig

    def layout(self, cfg: ContinuationConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        coords = {"case": np.array(cfg.cases), "point": np.arange(cfg.max_points),
                  "special": np.arange(MAX_SPECIAL)}
        d = ("case", "point")
        return coords, {
            "status": status_var(("case",)),
            "Theta": Var(d, np.float64, {"long_name": "Omega / omega0 along the branch"}),
            "max_abs_A": Var(d, np.float64, {"long_name": "max_n |A_n|"}),
            "u_amplitude": Var(d, np.float64, {"long_name": "u amplitude at the disordered site"}),
            "E_c": Var(d, np.float64, {"long_name": "E_c at the disordered site"}),
            "n_unstable": Var(d, np.int64, {"long_name": "eigenvalues with positive real part (-1: no point)"}),
            "iterations": Var(d, np.int64, {"long_name": "Newton iterations"}),
            "one_dof_root_distance": Var(d, np.float64,
                                         {"long_name": "|a - nearest polynomial root| (1-DOF cases)"}),
            "special_kind": Var(("case", "special"), np.int64,
                                {"long_name": "special point: 0 fold, 1 Hopf, 2 branch point (-1: none)",
                                 "flag_values": list(SPECIAL_KINDS.values()),
                                 "flag_meanings": " ".join(SPECIAL_KINDS)}),
            "special_Theta": Var(("case", "special"), np.float64, {"long_name": "Theta of the special point"}),
            "special_low": Var(("case", "special"), np.float64, {"long_name": "Theta interval containing it, low"}),
            "special_high": Var(("case", "special"), np.float64, {"long_name": "Theta interval containing it, high"}),
        }

    def tasks(self, cfg: ContinuationConfig) -> list[Task]:
        return [Task(i, {"case": (i, i + 1)}, {}) for i in range(len(cfg.cases))]

    def compute(self, cfg: ContinuationConfig, task: Task) -> TaskResult:
        name = cfg.cases[task.region["case"][0]]
        if name.startswith("one-dof"):
            chain = preset(name)
            lo, hi = cfg.one_dof_Theta
            start, stop = lo, hi
        else:
            _, regime, direction = name.split("-")
            lo, hi = getattr(cfg, f"Theta_range_{regime}")
            start, stop = (lo, hi) if direction == "up" else (hi, lo)
            chain = regime_chain(regime, cfg.case)
        chain = chain.replace(Theta=start)
        M = cfg.max_points
        br = continuation(chain, "Theta", start, stop, model=cfg.model, terms=cfg.terms, max_points=M,
                          ds=cfg.ds)
        n = min(M, len(br.p))

        def pad(x: object, fill: float, dt: type) -> np.ndarray:
            return np.concatenate([np.asarray(x, dtype=dt)[:n], np.full(M - n, fill, dtype=dt)])

        dist = np.full(M, np.nan)
        if name.startswith("one-dof"):
            fr = frequency_response(chain, np.asarray(br.p[:n]).tolist(), a_max=5.0)
            a = 2.0 * np.asarray(br.max_abs_A[:n])
            dist[:n] = np.nanmin(np.abs(fr.a - a[:, None]), axis=1)
        sk = np.full(MAX_SPECIAL, -1, np.int64)
        sT, sl, sh = (np.full(MAX_SPECIAL, np.nan) for _ in range(3))
        for j, sp in enumerate(br.special_points[:MAX_SPECIAL]):
            sk[j] = SPECIAL_KINDS[sp.kind]  # a kind the map does not know is a bug: KeyError
            sT[j] = sp.param
            sl[j], sh[j] = min(sp.interval), max(sp.interval)
        status = branch_status(br.status)
        failures: dict[str, str] = {} if status is Status.COMPLETED else {str(name): f"{status}: {br.message}"}
        return TaskResult({"status": np.array([int(status)], np.int8), "Theta": pad(br.p, np.nan, float)[None],
                           "max_abs_A": pad(br.max_abs_A, np.nan, float)[None],
                           "u_amplitude": pad(br.u_amplitude, np.nan, float)[None],
                           "E_c": pad(br.E_c, np.nan, float)[None], "n_unstable": pad(br.n_unstable, -1, np.int64)[None],
                           "iterations": pad(br.iterations, -1, np.int64)[None], "one_dof_root_distance": dist[None],
                           "special_kind": sk[None], "special_Theta": sT[None], "special_low": sl[None],
                           "special_high": sh[None]}, failures)


def branch_status(status: Status | str | int) -> Status:
    """The stored status of a branch: the solver's own (``completed``: the interval's end was
    reached; ``not_converged``: stopped at max_points, its message says so), or the labels of
    today's solver (``max_points`` is NOT_CONVERGED)."""
    if isinstance(status, str) and status == "max_points":
        return Status.NOT_CONVERGED
    return Status.parse(status)
