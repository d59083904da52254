"""First- vs second-order accuracy against the full lattice (Figs. "ValidationHardening/Softening").

From rest, the lattice profile max|u_n| over the retained window is compared with the
displacement amplitude reconstructed (Eq. "solu_1DOF") from the order-1 and order-2 steady
states; RMSE_eps and RMSE_eps2 are the root-mean-square differences over the sites.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import Chain
from ..solvers.run import SimulationResult, SteadyState, simulate, steady_state


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """sqrt(mean((a - b)^2)) over sites."""
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


@dataclass(frozen=True, eq=False)
class ChainValidation:
    chain: Chain
    lattice: SimulationResult
    order1: SteadyState
    order2: SteadyState

    @property
    def rmse_eps(self) -> float:
        return rmse(self.order1.u_amplitude, self.lattice.max_abs_u)

    @property
    def rmse_eps2(self) -> float:
        return rmse(self.order2.u_amplitude, self.lattice.max_abs_u)


def validate_chain(chain: Chain, *, lattice_method: str = "LSODA", amplitude_method: str = "DOP853",
                   rtol: float = 1e-6, atol: float = 1e-8, periods: float = 500, discard: float = 200,
                   samples_per_period: int = 1000, terms: str = "derived") -> ChainValidation:
    """The paper's protocol: lattice by LSODA over 500 cycles (200 discarded, 1000 points per
    cycle), amplitude equations by DOP853 from the lattice-at-rest state, both at rtol 1e-6,
    atol 1e-8."""
    lat = simulate(chain, "lattice", method=lattice_method, rtol=rtol, atol=atol, periods=periods,
                   discard=discard, samples_per_period=samples_per_period)
    o1 = steady_state(chain, "order1", method=amplitude_method, rtol=rtol, atol=atol)
    o2 = steady_state(chain, "order2", method=amplitude_method, rtol=rtol, atol=atol, terms=terms)
    return ChainValidation(chain, lat, o1, o2)
