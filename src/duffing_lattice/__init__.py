"""duffing-lattice: standing solitons in chains of damped, disordered Duffing oscillators
under superharmonic resonance."""

__version__ = "0.1.0"

from .cases import preset
from .params import Chain, ParameterError, PhysicalParameters
from .solvers.run import SimulationResult, SteadyState, simulate, steady_state

__all__ = ["Chain", "ParameterError", "PhysicalParameters", "SimulationResult", "SteadyState",
           "preset", "simulate", "steady_state", "__version__"]
