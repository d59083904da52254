"""duffing-lattice: standing solitons in chains of damped, disordered Duffing oscillators
under superharmonic resonance."""

__version__ = "0.1.0"

from .cases import preset
from .params import Chain, ParameterError, PhysicalParameters
from . import solvers  # noqa: F401  (dl.solvers.*)
from .solvers import steady as _steady  # noqa: F401  (dl.solvers.steady)
from .solvers.run import SimulationResult, SteadyState, ensemble, simulate, steady_state, steady_states

__all__ = ["Chain", "ParameterError", "PhysicalParameters", "SimulationResult", "SteadyState",
           "ensemble", "preset", "simulate", "steady_state", "steady_states", "__version__"]
