"""Disorder switched on and off in time on the full lattice (Fig. "TimeResponse").

The lattice starts from rest without disorder; at ``on_period`` the disorder f(20) = -0.06 k_l is
switched on, at ``off_period`` it is removed; the state is carried across the switches
(continuation in time). Stored: the envelope max|u_n| per forcing period over (time, site) and
the time response of the perturbed oscillator.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any

import numpy as np
from pydantic import Field, model_validator

from ..defaults import ATOL, LATTICE_BOUND, RTOL
from ..equations.lattice import Lattice
from ..solvers.batched import integrate_batch
from ..solvers.reference import PeriodEnvelope, default_max_steps, integrate
from ..status import Status
from .base import Study, Task, TaskResult, Var, register, status_var
from .common import chain_problems, raise_problems, regime_chain
from .fields import Float, Method, NonNegInt, PosInt, Positive, Regimes, StudyConfig


class DisorderToggleConfig(StudyConfig):
    """Settings of the disorder-toggle study (defaults: the paper's Fig. "TimeResponse")."""

    regimes: Regimes = ("hardening", "softening")
    Theta_hardening: Positive = 0.336
    Theta_softening: Positive = 0.312
    disorder: Float = -0.06
    on_period: NonNegInt = 200
    off_period: PosInt = 800
    periods: PosInt = 1400
    samples_per_period: Annotated[int, Field(strict=True, ge=8)] = 24
    # DOP853 runs on the compiled path with a mu(t) schedule (x19 faster than scipy's three
    # segments, envelopes equal to 1.4e-5); "LSODA" (the paper's integrator) runs on scipy.
    method: Method = "DOP853"
    rtol: Positive = RTOL
    atol: Positive = ATOL
    case: dict[str, Any] = Field(default_factory=dict)

    QUICK = MappingProxyType({"on_period": 30, "off_period": 130, "periods": 230})

    @model_validator(mode="after")
    def _rules(self) -> DisorderToggleConfig:
        p: list[tuple[str, str]] = []
        if not (self.on_period < self.off_period <= self.periods):
            p.append(("on_period/off_period", "must satisfy 0 <= on_period < off_period <= periods, got "
                      f"{self.on_period}, {self.off_period}, {self.periods}"))
        for r in self.regimes:
            p += chain_problems(r, self.case, {"Theta": (f"Theta_{r}", getattr(self, f"Theta_{r}")),
                                               "disorder": ("disorder", self.disorder)}, amplitude=False)
        raise_problems(p)
        return self


@register
class DisorderToggle(Study[DisorderToggleConfig]):
    name = "disorder-toggle"
    title = "Disorder switched on and off: induced localization and delocalization (full lattice)"
    Config = DisorderToggleConfig
    #: DOP853 runs on the compiled path with a mu schedule (False: scipy, segment by segment).
    compiled = True

    def layout(self, cfg: DisorderToggleConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        N = regime_chain(cfg.regimes[0], cfg.case).N
        M = cfg.periods * cfg.samples_per_period
        coords = {"regime": np.array(cfg.regimes), "period": np.arange(cfg.periods), "site": np.arange(N),
                  "i_time": np.arange(M)}
        return coords, {
            "status": status_var(("regime",)),
            "envelope": Var(("regime", "period", "site"), np.float64, {"long_name": "max |u_n| over the forcing period"}),
            "u_probe": Var(("regime", "i_time"), np.float64, {"long_name": "u of the perturbed oscillator"}),
            "t_probe": Var(("regime", "i_time"), np.float64, {"long_name": "t (dimensionless)"}),
        }

    def tasks(self, cfg: DisorderToggleConfig) -> list[Task]:
        return [Task(i, {"regime": (i, i + 1)}, {}) for i in range(len(cfg.regimes))]

    def compute(self, cfg: DisorderToggleConfig, task: Task) -> TaskResult:
        regime = cfg.regimes[task.region["regime"][0]]
        on = regime_chain(regime, cfg.case, Theta=getattr(cfg, f"Theta_{regime}"), disorder=cfg.disorder)
        off = on.replace(mu=0.0)
        T = 2 * np.pi / on.Theta
        probe = on.disordered_site
        env = PeriodEnvelope(on.N, T, cfg.periods, cfg.samples_per_period, probe)
        y = np.zeros(2 * on.N)
        env.initial(0.0, y)
        status = Status.COMPLETED
        failures: dict[str, str] = {}
        if cfg.method == "DOP853" and self.compiled:
            # the compiled path: one run with the mu schedule (restarted at each switch, as below)
            return self._compute_compiled(cfg, regime, on, off, T, probe, env)
        t0 = 0.0
        for chain, p_end in ((off, cfg.on_period), (on, cfg.off_period), (off, cfg.periods)):
            t1 = p_end * T
            if t1 <= t0:
                continue
            o = integrate(Lattice(chain).rhs, t0, y, t1, method=cfg.method, rtol=cfg.rtol, atol=cfg.atol,
                          max_steps=default_max_steps(cfg.method),
                          observers=[env], bound=LATTICE_BOUND)
            if o.status in (Status.DIVERGED, Status.FAILED):
                status = o.status
                failures[regime] = f"{status}: {o.message}"
                break
            y, t0 = o.y, o.t
        return TaskResult({"status": np.array([int(status)], np.int8), "envelope": env.envelope[None],
                           "u_probe": env.trace[None], "t_probe": env.t[None]}, failures)

    @staticmethod
    def _compute_compiled(cfg: DisorderToggleConfig, regime: str, on: Any, off: Any, T: float, probe: int,
                          env: PeriodEnvelope) -> TaskResult:
        """The three segments (off, on, off) as one compiled run with a mu schedule; the samples
        of the uniform grid go through the same :class:`PeriodEnvelope` as the scipy path's."""
        schedule = [(p * T, mu) for p, mu in ((cfg.on_period, on.mu), (cfg.off_period, np.zeros(on.N)))
                    if 0 < p < cfg.periods]
        t_eval = env.t_start + env.dt * np.arange(env.M)
        t_eval = t_eval[t_eval <= cfg.periods * T]
        r = integrate_batch("lattice", [off], np.zeros(2 * on.N), cfg.periods * T, t_eval=t_eval, schedule=schedule,
                            rtol=cfg.rtol, atol=cfg.atol, bound=LATTICE_BOUND, workers=1)
        status = Status.parse(r.status_names[0])
        status = Status.COMPLETED if status is Status.NOT_CONVERGED else status
        assert r.samples is not None
        Y = r.samples[0]
        filled = int(np.sum(np.all(np.isfinite(Y), axis=1)))
        env.j = filled
        if filled:
            env.consume(t_eval[:filled], Y[:filled].T)
        failures = {regime: f"{status}: compiled DOP853 stopped at t = {float(r.t[0]):.6g}"} \
            if status in (Status.DIVERGED, Status.FAILED) else {}
        return TaskResult({"status": np.array([int(status)], np.int8), "envelope": env.envelope[None],
                           "u_probe": env.trace[None], "t_probe": env.t[None]}, failures)
