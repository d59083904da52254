"""Compiled (numba) right-hand sides for a batch of chains, the batch innermost.

These are the fast-path twins of :meth:`Lattice.rhs <duffing_lattice.equations.lattice.Lattice.rhs>`
(Eq. "Eq mec normalizada") and :meth:`AmplitudeEquation.rhs
<duffing_lattice.equations.amplitude.AmplitudeEquation.rhs>` (Eq. "soliton", order 1 = the eps
part, Eq. "Seculares_1" in the rotating frame; order 2 = the whole equation, either with the
coefficients L1..L5, F_chi_l, F_chi_l_chi_l, F_chi_nl and the quintic term of Appendix table
"auxiliares_sec_2" (``terms="paper"``) or with the derived secular terms (``terms="derived"``)).
The amplitude kernels are generated, with their parameter packing, from the same term tables as
the numpy code (``equations/compiled.py``, written by ``python -m duffing_lattice.derive.codegen``),
so they agree with it to rounding (tests/test_batched.py: 1e-13 relative on random states and
chains); this module dispatches to them and packs the parameters.

Layout
------
A *lane group* of ``W`` trajectories is evaluated at once:

``y``   : float64, shape (2N, W)  state; column ``b`` is trajectory ``b`` (lattice: [u; u'],
          amplitude models: [Re A; Im A]).
``P``   : float64, shape (n_par, N, W)  per-site, per-trajectory parameters packed by
          :func:`pack_parameters` (zeta_eps, mu, K for the lattice; Lambda and the site-dependent
          coefficients of the generated kernels for the amplitude equations -- these carry Theta,
          sigma and Lambda), then two rows eps and Theta (the same at every site: row
          ``n_par - 2`` and ``n_par - 1``), so that eps and Theta may differ from lane to lane.
``t``   : float64, shape (W,)  the time of each lane (only the lattice is non-autonomous).

Every kernel is called as ``f(t, y, P, shared, scratch, out)``, with ``shared`` = (model code,
chi_l, chi_nl, wmix, sign, bc) of :func:`shared_arguments` and ``scratch`` = (S of shape
(:data:`N_SCRATCH`, N, W), work of shape (:data:`N_WORK`, W)), and writes dy/dt into ``out`` (2N, W). That
is the right-hand side the lane loop of :mod:`duffing_lattice.solvers.stepper` takes, so the
kernel itself is compiled as the loop's plug-in, with nothing around it. A lane group of one
(a single trajectory) takes :data:`ONE_LANE_KERNELS` instead: the amplitude kernels' generated
one-lane twins, the same statements and numbers without the lane loops' vectorization overhead.

The lane index is the innermost (contiguous) axis, so the loops over lanes have no branches and
vectorize (SIMD). Everything shared by a batch -- N, ``chi_l``, ``chi_nl``, ``sign``, the
boundary -- is passed once. The cost is O(N alpha) per lane and evaluation; no
N x N matrix is formed.

Lanes never interact: a lane's result does not depend on which other lanes are evaluated with
it, nor on its position (the kernels use no fast-math and no cross-lane reductions), which is
what makes the batched integrator's results independent of batch size, order and worker count.
"""

from __future__ import annotations

import hashlib
import operator
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..defaults import DEFAULT_TERMS, TERMS
from ..errors import ParameterError
from ..jit import njit
from ..params import Chain, check_amplitude_chains, close_match, site_rows
from . import compiled, lanes, lattice_terms
from .coupling import mix_weights
from .lanes import BOUNDARY_CODES
from .lattice_terms import lattice_rhs

#: Model codes of the compiled code (order 2 has one code per set of terms).
MODEL_LATTICE, MODEL_ORDER1, MODEL_ORDER2_PAPER, MODEL_ORDER2_DERIVED = 0, 1, 2, 3
MODEL_CODES = {"lattice": MODEL_LATTICE, "order1": MODEL_ORDER1, "order2": MODEL_ORDER2_PAPER}
ORDER2_DERIVED = MODEL_ORDER2_DERIVED
#: Coefficient sets of the order-2 equation the kernels implement.
FAST_TERMS = ("paper", "derived")
#: Trailing rows of the packed parameters: eps and Theta of the lane (constant over the sites).
N_LANE_ROWS = 2
#: Rows of the packed parameters, by model code (the lattice: zeta_eps, mu, K), eps and Theta included.
N_PAR = {MODEL_LATTICE: 3 + N_LANE_ROWS, MODEL_ORDER1: compiled.N_ROWS["order1"] + N_LANE_ROWS,
         MODEL_ORDER2_PAPER: compiled.N_ROWS["order2_printed"] + N_LANE_ROWS,
         MODEL_ORDER2_DERIVED: compiled.N_ROWS["order2_derived"] + N_LANE_ROWS}
#: Rows of the scratch arrays needed by :func:`eval_rhs`: ``S`` (N_SCRATCH, N, W) and ``work``
#: (N_WORK, W): the most that a generated kernel (``compiled.SCRATCH_ROWS``, ``WORK_ROWS``) or the
#: lattice (``lattice_terms.WORK_ROWS``) uses.
N_SCRATCH = max(compiled.SCRATCH_ROWS.values())
N_WORK = max(*compiled.WORK_ROWS.values(), lattice_terms.WORK_ROWS)
#: Source files of every compiled kernel the integrator inlines (hash them all to key a cache).
KERNEL_SOURCES = tuple(Path(str(m.__file__)) for m in (lanes, lattice_terms, compiled)) + (Path(__file__),)


def source_digest() -> str:
    """sha256 of :data:`KERNEL_SOURCES`: changes whenever any inlined kernel changes."""
    h = hashlib.sha256()
    for path in KERNEL_SOURCES:
        h.update(path.read_bytes())
    return h.hexdigest()


_PACK = {MODEL_ORDER1: compiled.pack_order1, MODEL_ORDER2_PAPER: compiled.pack_order2_printed,
         MODEL_ORDER2_DERIVED: compiled.pack_order2_derived}


#: The kernel of each model code, all of the calling convention above.
KERNELS = {MODEL_LATTICE: lattice_rhs, MODEL_ORDER1: compiled.order1_rhs, MODEL_ORDER2_PAPER: compiled.order2_printed_rhs,
           MODEL_ORDER2_DERIVED: compiled.order2_derived_rhs}
#: The kernel of each model code for a lane group of one (W = 1): the amplitude kernels'
#: ``_one_lane`` twins (the same statements, bitwise the same numbers); the lattice kernel has its
#: one-lane path inside.
ONE_LANE_KERNELS = {MODEL_LATTICE: lattice_rhs, MODEL_ORDER1: compiled.order1_rhs_one_lane,
                    MODEL_ORDER2_PAPER: compiled.order2_printed_rhs_one_lane,
                    MODEL_ORDER2_DERIVED: compiled.order2_derived_rhs_one_lane}


@njit(refcount=False)
def eval_rhs(t: Any, y: Any, P: Any, shared: Any, scratch: Any, out: Any) -> None:
    """The kernel of the model code ``shared[0]`` (:data:`MODEL_LATTICE`, :data:`MODEL_ORDER1`,
    :data:`MODEL_ORDER2_PAPER`, :data:`MODEL_ORDER2_DERIVED`), called as above."""
    model = shared[0]
    if model == MODEL_LATTICE:
        lattice_rhs(t, y, P, shared, scratch, out)
    elif model == MODEL_ORDER2_DERIVED:
        compiled.order2_derived_rhs(t, y, P, shared, scratch, out)
    elif model == MODEL_ORDER2_PAPER:
        compiled.order2_printed_rhs(t, y, P, shared, scratch, out)
    else:
        compiled.order1_rhs(t, y, P, shared, scratch, out)


# --- packing (Python) ---------------------------------------------------------------------------
#: What the chains of one batch share; eps, Theta (so sigma, Lambda) and the per-site arrays may differ.
SHARED_FIELDS = ("N", "alpha", "chi_l", "chi_nl", "sign", "boundary")
#: A chain's values of :data:`SHARED_FIELDS`, as a tuple (chains with equal tuples share a batch).
shared_key = operator.attrgetter(*SHARED_FIELDS)


def check_model(model: str, terms: str = DEFAULT_TERMS) -> int:
    """The model code of ``model`` (``lattice``, ``order1``, ``order2``) with ``terms``.

    ``terms`` selects the order-2 coefficients (``"derived"``, the default: the engine's
    derivation; ``"paper"``: Appendix table "auxiliares_sec_2"); order 1 and the lattice do not
    depend on it.
    """
    problems = []
    if model not in MODEL_CODES:
        problems.append(("model", f"unknown model {model!r}; use one of {tuple(MODEL_CODES)}"
                         + close_match(str(model), MODEL_CODES)))
    if terms not in TERMS:
        problems.append(("terms", f"must be one of {TERMS}, got {terms!r}" + close_match(str(terms), TERMS)))
    elif terms not in FAST_TERMS:
        problems.append(("terms", f"terms={terms!r} has no compiled kernel (available: {FAST_TERMS}); "
                                  f"use the reference path"))
    if problems:
        raise ParameterError(problems)
    if model == "order2" and terms == "derived":
        return MODEL_ORDER2_DERIVED
    return MODEL_CODES[model]


def check_batch(chains: Sequence[Chain], model: str) -> Chain:
    """Check that every chain of a batch shares the batch-wide parameters; return the first.

    eps, Theta (with sigma and Lambda) and the per-site ``zeta_eps``, ``mu``, ``K`` may differ
    between the chains of one batch; :data:`SHARED_FIELDS` may not.
    """
    if isinstance(chains, Chain):
        chains = [chains]
    chains = list(chains)
    if not chains:
        raise ParameterError([("chains", "must contain at least one Chain")])
    bad = [i for i, c in enumerate(chains) if not isinstance(c, Chain)]
    if bad:
        raise ParameterError([("chains", f"items {bad[:5]} are not Chain objects")])
    ref = chains[0]
    problems = []
    key = shared_key(ref)
    same = all(shared_key(c) == key for c in chains)     # one pass; the fields by name only if not
    for name in () if same else SHARED_FIELDS:
        v0 = getattr(ref, name)
        diff = [i for i, c in enumerate(chains) if getattr(c, name) != v0]
        if diff:
            problems.append((name, f"must be the same for every chain of a batch (chain 0 has {v0!r}, "
                                   f"chains {diff[:5]} differ); split the batch by {name}"))
    if problems:
        raise ParameterError(problems)
    if model in ("order1", "order2"):
        check_amplitude_chains(chains)
    return ref


def pack_parameters(model: str, chains: Sequence[Chain], terms: str = DEFAULT_TERMS) -> np.ndarray:
    """Per-site, per-chain parameters of a batch, shape (B, n_par, N), float64.

    lattice: rows zeta_eps, mu, K. Amplitude models: the rows of the generated kernel
    (``compiled.pack_*``: Lambda, then the site-dependent coefficients of the term table and the
    bond sum of Lambda, with the first chain's chi_l and boundary: those of the batch). Then, for
    every model, the rows eps and Theta (:data:`N_LANE_ROWS`).
    """
    code = check_model(model, terms)
    chains = list(chains)
    B, N = len(chains), chains[0].N
    P = np.empty((B, N_PAR[code], N))
    if code == MODEL_LATTICE:
        for i, c in enumerate(chains):
            P[i, 0], P[i, 1], P[i, 2] = c.zeta_eps, c.mu, c.K
    else:
        # the generated pack is elementwise: all chains in one call (B, N) / (B, 1)
        def column(name: str) -> np.ndarray:
            return np.array([getattr(c, name) for c in chains], dtype=float)[:, None]
        # A forcing near the float range (F = 1e308) overflows the coefficients to inf / NaN, and the
        # run then ends diverged at its first step: that status is the report, not ~15 RuntimeWarnings.
        with np.errstate(over="ignore", invalid="ignore"):
            P[:, :-N_LANE_ROWS] = _PACK[code](site_rows(chains, "Lambda"), site_rows(chains, "mu"),
                                              site_rows(chains, "zeta_eps"), column("Theta"), column("sigma"),
                                              column("sign"), chains[0].chi_l, chains[0].boundary).transpose(1, 0, 2)
    P[:, -2] = np.array([c.eps for c in chains])[:, None]
    P[:, -1] = np.array([c.Theta for c in chains])[:, None]
    return P


def shared_arguments(chain: Chain, code: int) -> tuple[Any, ...]:
    """The kernels' ``shared`` = ``(code, chi_l, chi_nl, wmix, sign, bc)`` of a batch of model
    ``code``: fresh writable arrays and fixed scalar types, so that every batch has the same
    argument types and one compiled loop serves all."""
    chi_l = np.array(chain.chi_l, dtype=np.float64).reshape(-1)
    chi_nl = np.array(chain.chi_nl, dtype=np.float64).reshape(-1)
    return (np.int64(code), chi_l, chi_nl, np.array(mix_weights(chain.chi_l), dtype=np.float64), float(chain.sign),
            np.int64(BOUNDARY_CODES[chain.boundary]))


def rhs_batch(model: str, chains: Sequence[Chain], t: Any, Y: np.ndarray, terms: str = DEFAULT_TERMS) -> np.ndarray:
    """Evaluate the compiled right-hand side for a batch, in the (B, 2N) layout.

    Parameters
    ----------
    model : {"lattice", "order1", "order2"}
    chains : sequence of Chain, length B (sharing :data:`SHARED_FIELDS`)
    t : float or array_like, shape (B,)
    Y : ndarray, shape (B, 2N)
    terms : {"derived", "paper"}

    Returns
    -------
    ndarray, shape (B, 2N): row b equals ``make_equation(chains[b], model, terms).rhs(t[b], Y[b])``.
    """
    code = check_model(model, terms)
    ref = check_batch(chains, model)
    chains = list(chains) if not isinstance(chains, Chain) else [chains]
    Y = np.asarray(Y, dtype=np.float64)
    B = len(chains)
    if Y.shape != (B, 2 * ref.N):
        raise ParameterError([("Y", f"must have shape (B, 2N) = {(B, 2 * ref.N)}, got {Y.shape}")])
    tv = np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=np.float64), (B,)))
    P = np.ascontiguousarray(pack_parameters(model, chains, terms).transpose(1, 2, 0))
    yl = np.ascontiguousarray(Y.T)
    out = np.empty_like(yl)
    S = np.empty((N_SCRATCH, ref.N, B))
    work = np.empty((N_WORK, B))
    eval_rhs(tv, yl, P, shared_arguments(ref, code), (S, work), out)
    return np.ascontiguousarray(out.T)
