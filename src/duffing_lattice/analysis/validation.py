"""First- vs second-order accuracy against the full lattice (Figs. "ValidationHardening/Softening").

From rest, the lattice profile max|u_n| over the retained window is compared with the
displacement amplitude reconstructed (Eq. "solu_1DOF") from the order-1 and order-2 steady
states; RMSE_eps and RMSE_eps2 are the root-mean-square differences over the sites.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..defaults import ATOL, DEFAULT_TERMS, DISCARD, PERIODS, RTOL, SAMPLES_PER_PERIOD
from ..params import Chain
from ..solvers.run import SimulationResult, SteadyState, simulate, steady_state


def rmse(a: npt.ArrayLike, b: npt.ArrayLike) -> float:
    """sqrt(mean((a - b)^2)) over sites."""
    return float(np.sqrt(np.mean((np.asarray(a, dtype=float) - np.asarray(b, dtype=float)) ** 2)))


@dataclass(frozen=True, eq=False)
class ChainValidation:
    chain: Chain
    lattice: SimulationResult
    order1: SteadyState
    order2: SteadyState

    @property
    def lattice_profile(self) -> npt.NDArray[np.float64]:
        """max|u_n| of the lattice over the retained window (NaN where the run gave none)."""
        u = self.lattice.max_abs_u
        return np.full(self.chain.N, np.nan) if u is None else np.asarray(u, dtype=float)

    @property
    def rmse_eps(self) -> float:
        return rmse(self.order1.u_amplitude, self.lattice_profile)

    @property
    def rmse_eps2(self) -> float:
        return rmse(self.order2.u_amplitude, self.lattice_profile)


def validate_chain(chain: Chain, *, lattice_method: str = "DOP853", amplitude_method: str = "DOP853",
                   rtol: float = RTOL, atol: float = ATOL, periods: float = PERIODS, discard: float = DISCARD,
                   samples_per_period: int = SAMPLES_PER_PERIOD, terms: str = DEFAULT_TERMS) -> ChainValidation:
    """The paper's protocol: the lattice over 500 cycles (200 discarded, 1000 points per cycle),
    amplitude equations by DOP853 from the lattice-at-rest state, both at rtol 1e-6, atol 1e-8.
    The lattice runs on the compiled DOP853 unless ``lattice_method`` names another (the paper's
    is ``"LSODA"``, on scipy: as accurate here, about 12x slower). ``terms`` reaches both amplitude runs: the order-2 equation and the order-1
    reconstruction (whose lambda-coupling term follows it, Eq. "solu_1DOF")."""
    lat = simulate(chain, "lattice", method=lattice_method, rtol=rtol, atol=atol, periods=periods,
                   discard=discard, samples_per_period=samples_per_period)
    o1 = steady_state(chain, "order1", method=amplitude_method, rtol=rtol, atol=atol, terms=terms)
    o2 = steady_state(chain, "order2", method=amplitude_method, rtol=rtol, atol=atol, terms=terms)
    return ChainValidation(chain, lat, o1, o2)
