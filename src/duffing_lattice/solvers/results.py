"""The base of every result object: how the run ended, what it cost, how it was asked for.

Results are immutable: the dataclass is frozen and ``settings`` is a read-only mapping. Every
solver's result (time integrations, batches, Newton, continuation branches, shooting) derives
from :class:`Result`, so a caller reads ``status``, ``message``, ``nfev``, ``t_end`` and
``settings`` the same way everywhere.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from ..errors import SolverError
from ..provenance import provenance
from ..status import Status


def _frozen(mapping: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping or {}))


@functools.cache
def _process_provenance() -> Mapping[str, str]:
    """This process's provenance, frozen once: every result made here shares the one mapping."""
    return _frozen(provenance())


#: CF attributes of the observables that results and stores hold per run and per site: the one
#: place their names and units are written (``ensemble``, ``store.result_dataset`` and the
#: studies' per-sample variables take them from here). Dimensionless quantities have units "1".
OBSERVABLE_ATTRS: Mapping[str, Mapping[str, str]] = MappingProxyType({
    "A_abs": MappingProxyType({"long_name": "|A_n| at the end of the run", "units": "1"}),
    "A_phase": MappingProxyType({"long_name": "arg A_n at the end of the run", "units": "rad"}),
    "u_amplitude": MappingProxyType({"long_name": "reconstructed max_t |u_n| (Eq. solu_1DOF)", "units": "1"}),
    "E_c": MappingProxyType({"long_name": "kinetic energy over one period (Eq. E_c)", "units": "1"}),
    "t_end": MappingProxyType({"long_name": "time reached", "units": "1 (t = omega0 t_f)"}),
    "nfev": MappingProxyType({"long_name": "right-hand-side evaluations", "units": "1"}),
    "max_abs_u": MappingProxyType({"long_name": "max |u_n| over the retained window", "units": "1"}),
    "harmonic_Theta_abs": MappingProxyType({"long_name": "amplitude of u_n at Theta", "units": "1"}),
    "harmonic_3Theta_abs": MappingProxyType({"long_name": "amplitude of u_n at 3 Theta", "units": "1"}),
    "harmonic_Theta_phase": MappingProxyType({"long_name": "phase of u_n at Theta", "units": "rad"}),
    "harmonic_3Theta_phase": MappingProxyType({"long_name": "phase of u_n at 3 Theta", "units": "rad"}),
})


def observable_attrs(name: str, **changes: str) -> dict[str, str]:
    """The CF attributes of observable ``name`` (:data:`OBSERVABLE_ATTRS`), some replaced
    (e.g. a study's own ``long_name``), as a new dict."""
    return {**OBSERVABLE_ATTRS[name], **changes}


def read_only(a: Any) -> Any:
    """``a`` as an array that cannot be written (None stays None): a result's arrays, so that
    a frozen result cannot change under its status."""
    if a is None:
        return None
    a = np.asarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False, kw_only=True)
class Result:
    """Fields shared by every result (keyword-only, after each subclass's own fields).

    Attributes
    ----------
    status : Status
        How the run ended (one vocabulary for every solver and store).
    message : str
        Why, in words (the solver's own message where it gave one).
    nfev : int
        Right-hand-side (or residual) evaluations.
    t_end : float
        Time reached (time integrations); NaN where there is no time.
    settings : Mapping[str, Any]
        The options the run was made with (read-only).
    provenance : Mapping[str, str]
        Package version and git revision.
    """

    status: Status
    message: str = ""
    nfev: int = 0
    t_end: float = float("nan")
    settings: Mapping[str, Any] = field(default_factory=dict)
    provenance: Mapping[str, str] = field(default_factory=_process_provenance)

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status.parse(self.status))
        object.__setattr__(self, "settings", _frozen(self.settings))
        if self.provenance is not _process_provenance():
            object.__setattr__(self, "provenance", _frozen(self.provenance))

    # mappingproxy does not pickle: send plain dicts, freeze again on arrival (process pools).
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["settings"] = dict(self.settings)
        state["provenance"] = dict(self.provenance)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)
        object.__setattr__(self, "settings", _frozen(self.settings))
        object.__setattr__(self, "provenance", _frozen(self.provenance))

    @property
    def ok(self) -> bool:
        """True where the run reached its goal (converged, or completed where there is no criterion)."""
        return self.status in (Status.CONVERGED, Status.COMPLETED)

    def raise_for_status(self) -> None:
        """Raise :class:`~duffing_lattice.errors.SolverError` unless :attr:`ok`."""
        if not self.ok:
            raise SolverError(f"{self.status}: {self.message or self.status.message}", self.status)
