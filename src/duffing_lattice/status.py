"""The one status vocabulary of duffing-lattice.

Every run of every solver ends with a :class:`Status`: the result objects of the scipy path and
of the compiled path, Newton and continuation, and the per-sample ``status`` variables of the
stored Datasets (as CF ``flag_values`` / ``flag_meanings``). The integer values are the ones
written to disk, so they never change; the compiled integrator uses the same integers.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any


class Status(IntEnum):
    """How a run ended (integers as stored; ``str(status)`` is the stored meaning)."""

    PENDING = -1
    CONVERGED = 0
    NOT_CONVERGED = 1
    PERIODIC = 2
    IRREGULAR = 3
    DIVERGED = 4
    FAILED = 5
    COMPLETED = 6

    def __str__(self) -> str:
        return self.name.lower()

    # A status also equals its label, so ``result.status == "converged"`` reads as it should.
    def __eq__(self, other: object) -> bool:
        if isinstance(other, str):
            return self.name.lower() == other
        return int(self) == other

    def __ne__(self, other: object) -> bool:
        return not self.__eq__(other)

    __hash__ = IntEnum.__hash__

    @property
    def label(self) -> str:
        """The stored meaning, e.g. ``"not_converged"``."""
        return self.name.lower()

    @property
    def message(self) -> str:
        """One sentence saying what the status means."""
        return _MESSAGES[self]

    @property
    def is_steady(self) -> bool:
        """True where the run reached the steady-state criterion (the only state drawn as a result)."""
        return self is Status.CONVERGED

    @classmethod
    def parse(cls, value: Status | str | int) -> Status:
        """A status from its label (``"converged"``), its integer code or itself."""
        if isinstance(value, Status):
            return value
        if isinstance(value, str):
            try:
                return cls[value.upper()]
            except KeyError:
                raise ValueError(f"unknown status {value!r}; known: {labels()}") from None
        return cls(int(value))

    @classmethod
    def cf_attrs(cls) -> dict[str, Any]:
        """CF flag attributes for a stored status variable."""
        return {"flag_values": [int(s) for s in cls], "flag_meanings": " ".join(s.label for s in cls),
                "long_name": "run status"}


_MESSAGES = {
    Status.PENDING: "not computed yet",
    Status.CONVERGED: "the steady-state criterion was met (Newton: the residual fell below its tolerance)",
    Status.NOT_CONVERGED: "still settling when the time, iteration or point budget ran out",
    Status.PERIODIC: "a bounded, recurring (limit-cycle) response: no steady state",
    Status.IRREGULAR: "a bounded, non-recurring response: no steady state",
    Status.DIVERGED: "the state became non-finite or exceeded its divergence bound",
    Status.FAILED: "the solver stopped on an error (step size, singular Jacobian, step budget)",
    Status.COMPLETED: "finished (a computation without a convergence test: a branch, a check point)",
}


def labels() -> tuple[str, ...]:
    """Every status label, in code order."""
    return tuple(s.label for s in Status)


#: Integer codes for compiled code (numba reads module-level ints as constants).
PENDING, CONVERGED, NOT_CONVERGED, PERIODIC, IRREGULAR, DIVERGED, FAILED, COMPLETED = (int(s) for s in Status)
