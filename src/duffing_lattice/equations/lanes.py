"""Integer codes and the neighbour rule shared by the compiled (numba) kernels.

The compiled code receives the boundary condition and the model as integers; these names are
the only place their values are written.
"""

from __future__ import annotations

from ..jit import njit

from ..params import BOUNDARIES

#: Boundary codes of the compiled code (the order of ``params.BOUNDARIES``).
BC_FIXED, BC_FREE, BC_PERIODIC = (BOUNDARIES.index(b) for b in ("fixed", "free", "periodic"))
BOUNDARY_CODES = {name: i for i, name in enumerate(BOUNDARIES)}


@njit(inline="always", refcount=False)
def neighbour(n: int, m: int, N: int, bc: int, side: int) -> tuple[int, float, float]:
    """Index and weights of the m-th neighbour on ``side`` (+1/-1) of site n.

    The neighbour difference X_n - X_{n+side*m} is ``ws * X_n - wn * X_j``: inside the chain
    ``(j, 1, 1)``; fixed ends ``(n, 1, 0)`` (X = 0 outside); free ends ``(n, 0, 0)`` (no
    spring); periodic wraps around (like ``np.roll`` in ``equations/coupling.py``).
    """
    j = n + side * m
    if bc == BC_PERIODIC:
        return j % N, 1.0, 1.0
    if j >= 0 and j < N:
        return j, 1.0, 1.0
    if bc == BC_FIXED:
        return n, 1.0, 0.0
    return n, 0.0, 0.0
