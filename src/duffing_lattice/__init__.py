"""duffing-lattice: standing solitons in chains of damped, disordered Duffing oscillators
under superharmonic resonance.

The public API is this module: the parameters (:class:`Chain`, :class:`PhysicalParameters`,
:func:`preset`), the solvers (:func:`simulate`, :func:`simulations`, :func:`steady_state`, :func:`steady_states`,
:func:`ensemble`, :func:`continuation`, :func:`newton_steady`), their result types, the status
vocabulary (:class:`Status`) and the errors (:class:`ParameterError` for bad input,
:class:`SolverError` for a solve that did not give the one answer asked for).
"""

from .cases import preset
from .errors import ParameterError, SolverError
from .params import Chain, PhysicalParameters
from .provenance import version as _version
from .solvers.batched import BatchResult
from .solvers.continuation import Branch, ContinuationOptions, SpecialKind, SpecialPoint, continuation
from .solvers.newton import NewtonResult, newton_steady
from .solvers.run import ensemble, simulate, simulations, steady_state, steady_states
from .solvers.time_results import SimulationResult, SteadyState
from .status import Status

__version__ = _version()

__all__ = ["BatchResult", "Branch", "Chain", "ContinuationOptions", "NewtonResult", "ParameterError",
           "PhysicalParameters", "SimulationResult", "SolverError", "SpecialKind", "SpecialPoint", "Status",
           "SteadyState", "continuation", "ensemble", "newton_steady", "preset", "simulate", "simulations",
           "steady_state",
           "steady_states", "__version__"]
