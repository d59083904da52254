"""Exception types. Each subclasses a built-in, so ``except ValueError`` still works.

* :class:`ParameterError` (``ValueError``): bad input, every bad field at once.
* :class:`SolverError` (``RuntimeError``): a solve the caller asked one answer of did not give one.
* :class:`StoreError` (``RuntimeError``): a stored result cannot be used (resume mismatch, damage, lock).
* :class:`ExecutorError` (``RuntimeError``): the execution back end cannot run (unreachable scheduler).
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np


class ParameterError(ValueError):
    """Invalid model input. ``problems`` lists every bad field as ``(field, message)``."""

    def __init__(self, problems: Sequence[tuple[str, str]]):
        self.problems = [(str(name), str(msg)) for name, msg in problems]
        lines = [f"{name}: {msg}" for name, msg in self.problems]
        if len(lines) == 1:
            text = lines[0]
        else:
            text = f"{len(lines)} invalid parameters: " + "; ".join(lines)
        super().__init__(text)

    def __reduce__(self) -> tuple[Any, ...]:
        # Picklable, so that a process pool can send it back from a worker.
        return (type(self), (self.problems,))


class SolverError(RuntimeError):
    """A solve did not reach an answer; ``status`` is the :class:`~duffing_lattice.status.Status`."""

    def __init__(self, message: str, status: Any = None):
        self.status = status
        super().__init__(message)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (str(self), self.status))


class StoreError(RuntimeError):
    """A study store cannot be used as asked (a resume of another config, a damaged or locked store)."""


class ExecutorError(RuntimeError):
    """The execution back end cannot run the work (for example an unreachable Dask scheduler)."""


#: Exceptions that mean "this sample (or task) has no answer" for a numerical reason, recorded as
#: ``failed`` with their type and message; anything else is a programming error and stops the run.
#: A ParameterError here is one sample's input (a perturbed chain out of range): a study's own
#: settings are validated before any task runs.
NUMERICAL_ERRORS: tuple[type[BaseException], ...] = (FloatingPointError, ZeroDivisionError, OverflowError,
                                                      np.linalg.LinAlgError, SolverError, ParameterError)
