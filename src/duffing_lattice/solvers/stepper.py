"""A compiled DOP853 lane scheduler that knows no physics.

:func:`make_integrator` builds the compiled integrator for one observer and one event, given as
numba-jitted plug-ins, and any right-hand side, passed to it as a first-class function
(:func:`compile_rhs`); the stepper itself only knows the method of
:mod:`duffing_lattice.solvers.dop853` and scipy's step-size rules, so that it takes
``solve_ivp(method="DOP853")``'s steps exactly (same initial step, error norm, step control, minimum
step, clipping onto ``t_end`` and 7th-degree dense output).

Lanes
-----
``W`` trajectories are integrated side by side, the lane index innermost (shape ``(n, W)``), so
each stage is one call of the right-hand side for the whole lane group. Each lane has its own
time, step, acceptance and end; a finished lane is retired and the next trajectory of the queue
takes its place. Lanes never exchange numbers, so a trajectory's result is bitwise independent of
which others share its group. The per-lane bookkeeping lives in three small arrays, row by row:
``clock`` (float: ``T, T_NEW, H, H_ABS, MIN_STEP, ERR5, ERR3, D1, T_END``), ``count`` (int:
``TRAJ, FINISH, NFEV, NACC, NREJ, SEG``) and ``flag`` (bool: ``FRESH, REJECTED, INIT, ACTIVE,
ACCEPTED, DENSE, CANDIDATE, NEW, BAD, WIDE``). What every lane of a step needs (the bounds test, the
acceptance's copies) runs over the whole group, lane innermost, rather than lane by lane down
strided columns.

The evaluations that only some lanes of a step need (the dense output's extra stages; every stage
in the tail of a batch, when few lanes still have a trajectory) are made for the whole group when
many lanes need them, and on a packed group of those lanes alone when at most a quarter of the
group does (:func:`packed_rhs`: their columns gathered, the right-hand side called for k lanes,
the result scattered back). A lane's arithmetic does not depend on the width of its group, so the
numbers are the same bitwise; a group with a few lanes in the late window of the amplitude models
(a softening Monte Carlo at 10 % disorder: 85 % of the steps, 3.3 lanes of 32 on average) no
longer evaluates three stages for all 32. The event's probes stay whole-group evaluations: they
are ~2.5 % of a hardening batch's, and packing them as well cost 0.4 s more of a first
compilation.

Segments
--------
A trajectory is a sequence of segments, each with its own packed parameters and end time (one
segment without a schedule; a piecewise-constant mu(t) gives one per breakpoint). The step is
clipped onto the end of the segment (``T_END``) exactly as onto ``t_end``; there the next
segment's parameters are loaded and a fresh initial step is selected from the new right-hand
side, so the lane takes the steps of scipy's ``solve_ivp`` restarted at the breakpoint. The end
time of the last segment is the trajectory's own ``t_end``, so trajectories of one batch may end
at different times (whole periods of their own Theta).

Returning to Python
-------------------
The loop keeps all its state in a workspace (:func:`workspace`) and returns after ``budget``
steps, so the caller can check for Ctrl-C and a wall-time budget between slices and resume; a
slice of a few thousand steps costs a few milliseconds.

Plug-ins (all ``numba.njit`` functions)
---------------------------------------
``rhs(t, y, P, shared, scratch, out)``
    dy/dt for a lane group: ``t`` (W,), ``y`` (n, W), ``P`` (n_par, m, W) the lanes' own
    parameters (row ``P_all[q]`` of the trajectory ``q`` in the lane), ``shared`` and ``scratch``
    tuples passed through untouched, ``out`` (n, W) written. The first argument of the loop, not
    bound into it: one compiled loop serves every right-hand side of the same argument types.
:class:`Observer` ``(reset, due, update, retire)``
    ``reset(obs, b, q)`` when lane ``b`` takes the new trajectory ``q``; ``due(obs, b, t_old, t_new)``:
    0 unless the accepted step (t_old, t_new] holds a time the observer wants, else how many leading
    state components it reads there (the 3 extra dense-output stages are then evaluated, and the
    coefficients of those components; 2 stages where the state is [q; q'] and only q is read:
    the last one's derivative of q is q' of its stage state, see ``n_q`` in :func:`_run_lanes`);
    ``update(obs, b, q, t_old, t_new, F, y)`` reads the dense
    output (:func:`dense_value` with the coefficients ``F``) for trajectory ``q``;
    ``retire(obs, b, q)`` when the lane's trajectory ends.
:class:`Event` ``(probes, test, probe, decide)``
    After an accepted step, ``test(ev, b, y, f)`` (cheap, from the state and the FSAL derivative);
    where it holds, the stepper evaluates the right-hand side at ``probes(ev)`` states written by
    ``probe(ev, k, b, candidate, y, f, out)`` (for the whole group: non-candidate lanes write any
    finite state) and ``decide(ev, b, values)`` returns a status code that ends the trajectory, or
    -1. Each probe costs one evaluation per candidate lane.

Statuses are :mod:`duffing_lattice.status` codes: ``FAILED`` when the step falls below
10 ulp(t) or after ``max_steps`` accepted steps, ``DIVERGED`` when the initial state or a state
after an accepted step is non-finite or exceeds ``bound``, ``NOT_CONVERGED`` at ``t_end``, and what the event decides.

Caching
-------
Numba's on-disk cache (``cache=True``) is invalidated only when the file of the cached function
changes, not when a callee compiled into it (a kernel of ``equations/compiled.py``, an observer)
does. The loop and each right-hand side are therefore compiled, at first use, as copies
(:func:`bind_plugins`) whose ``__qualname__`` carries :func:`source_digest` of everything compiled
into them: the source files of every jitted function reachable from the template and its
plug-ins (followed through their globals and module attributes) and the values of the global
constants they read. Numba names its cache files after the qualified name, so a changed kernel
gives a new name and a fresh compilation; a stale cache entry can never be found, while an
unchanged tree loads from the cache (tests/test_batched.py edits a kernel two files away and
checks both). Only public numba (``njit(signature, cache=True)``, ``is_jitted``, ``py_func``,
``typeof``, ``types.FunctionType``) is used, with two undocumented ``njit`` target options,
``no_cfunc_wrapper`` and ``_nrt`` (:mod:`duffing_lattice.jit`; tests/test_batched.py checks that
this numba honours both), and nothing happens at import. The loop, its plug-ins and the kernels
allocate nothing, so they are compiled without reference counting (``refcount=False``).

Why the observer and the event are globals and the right-hand side an argument: bound as
globals, the plug-ins are compile-time constants, direct calls inlined into the loop. A jitted
function passed as a plain argument is a "dynamic global" to numba that cannot be cached; typed
as a first-class function (``types.FunctionType`` in an explicit signature) it can, and the loop
is compiled once for every kernel of that signature: a first run compiles the loop and its own
kernel (about 12 s here), a second model its kernel only (1.1-1.6 s), where one loop per model
took 7-9 s each. The price is an indirect call per stage (a lane group's whole evaluation). The
kernel is the plug-in itself (``equations/kernels.py``'s calling convention): a wrapper around it
cost a compilation per model and, at one lane, 14 % of a lattice run.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import math
import os
import types
from typing import Any, Callable, Iterator, NamedTuple

import numpy as np
from ..jit import compiling, njit
from numba.extending import is_jitted
from numpy.typing import NDArray

from ..status import DIVERGED, FAILED, NOT_CONVERGED
from .dop853 import (A, B, C, D, E3, E3_WEIGHT, E5, ERROR_EXPONENT, INITIAL_DEFAULT_STEP, INITIAL_FRACTION,
                     INITIAL_MAX_GROWTH, INITIAL_SHRINK, INITIAL_SMALL_NORM, INITIAL_TINY_NORM, INTERPOLATOR_POWER,
                     MAX_FACTOR, MIN_FACTOR, MIN_STEP_ULPS, N_STAGES, N_STAGES_EXTENDED, SAFETY)

__all__ = ["Observer", "Event", "Integrator", "make_integrator", "compile_rhs", "compile_rhs_for", "type_key",
           "bind_plugins", "source_digest", "compiled_sources", "dense_value"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

# Rows of the per-lane arrays.
T, T_NEW, H, H_ABS, MIN_STEP, ERR5, ERR3, D1, T_END = range(9)   # clock (float)
N_CLOCK = 9
TRAJ, FINISH, NFEV, NACC, NREJ, SEG = range(6)                    # count (int)
N_COUNT = 6
FRESH, REJECTED, INIT, ACTIVE, ACCEPTED, DENSE, CANDIDATE, NEW, BAD, WIDE = range(10)  # flag (bool)
N_FLAG = 10
#: Slots of the workspace tuple (:func:`workspace`), kept between calls of a resumable loop.
WS_CURSOR = 14
#: Byte alignment of the loop's float arrays (:func:`aligned_zeros`): a cache line.
ALIGN = 64
#: The exponent of the initial-step formula h1 = (0.01 / max(d1, d2))^(1 / (order + 1)).
INITIAL_EXPONENT = -ERROR_EXPONENT
#: The stages that enter the dense output's coefficients F_3..F_6 (a nonzero in their column of D;
#: DOP853's D has one pattern of zeros for every row, tests/test_dop853.py), in order.
D_STAGES = np.flatnonzero(np.any(D != 0.0, axis=0)).astype(np.int64)


class Observer(NamedTuple):
    """The four jitted functions of an observer (see the module docstring)."""

    reset: Callable[..., Any]
    due: Callable[..., Any]
    update: Callable[..., Any]
    retire: Callable[..., Any]


class Event(NamedTuple):
    """The four jitted functions of an event (see the module docstring)."""

    probes: Callable[..., Any]
    test: Callable[..., Any]
    probe: Callable[..., Any]
    decide: Callable[..., Any]

    def n_probes(self, ev: tuple[Any, ...]) -> int:
        """``probes(ev)`` from Python, through the plug-in's Python function: calling the jitted
        one from Python would load (or compile) one more function of its own at every start."""
        return int(getattr(self.probes, "py_func", self.probes)(ev))


# --- physics-free pieces of the step -------------------------------------------------------------
@njit(inline="always", refcount=False)
def nonzero_span(coef: FloatArray, s: int) -> tuple[int, int]:
    """The first and the last j < s with coef[j] != 0 (-1, -1 if none): where the sums of
    :func:`combine` and :func:`combine_lanes` start and end."""
    first = -1
    last = -1
    for j in range(s):
        if coef[j] != 0.0:
            if first < 0:
                first = j
            last = j
    return first, last


@njit(refcount=False)
def combine(coef: FloatArray, s: int, y: FloatArray, K: FloatArray, h: FloatArray, out: FloatArray,
            lo: int, yf: FloatArray, Kf: FloatArray, of: FloatArray) -> None:
    """out = y + (sum_{j<s} coef[j] K[j]) h, lane by lane, for the components from ``lo`` on
    (the rows before it are left as they are).

    The stages of scipy's ``rk_step`` (``y + np.dot(K[:s].T, a[:s]) * h``) and the new state
    (``y + h * np.dot(K[:-1].T, B)``); the sum runs over j in order, zero coefficients skipped.
    One pass over the arrays per nonzero coefficient: the first starts the sum (a row with one
    coefficient starts from 0.0), the last adds y and the step (the same numbers as summing from
    0.0 and scaling in passes of their own). ``yf``, ``Kf``, ``of``: y, K and out flat (n W,) and
    (stages, n W) (:func:`flat_views`).
    """
    n, W = y.shape
    nW = n * W
    # the flat index runs unsigned: numba wraps a signed index that may be negative (a select
    # per element, and these loops no longer vectorize: 2.2x slower with a first row known only
    # at run time); unsigned, one compiled combine serves every call as fast as the constant 0 did
    q0 = np.uint64(lo * W)
    m = np.uint64(nW) - q0
    first, last = nonzero_span(coef, s)
    if first == last:
        for q in range(m):
            of[q0 + q] = 0.0
    else:
        a = coef[first]
        for q in range(m):
            of[q0 + q] = a * Kf[first, q0 + q]
        for j in range(first + 1, last):
            a = coef[j]
            if a == 0.0:
                continue
            for q in range(m):
                of[q0 + q] += a * Kf[j, q0 + q]
    a = coef[last] if last >= 0 else 0.0
    jl = last if last >= 0 else 0
    if W == 1:
        h0 = h[0]
        for q in range(m):
            of[q0 + q] = yf[q0 + q] + (of[q0 + q] + a * Kf[jl, q0 + q]) * h0
    else:
        for i in range(lo, n):
            for b in range(W):
                out[i, b] = y[i, b] + (out[i, b] + a * K[jl, i, b]) * h[b]


@njit(refcount=False)
def combine_lanes(coef: FloatArray, s: int, y: FloatArray, K: FloatArray, h: FloatArray, out: FloatArray,
                  lo: int, lanes: IntArray, k: int) -> None:
    """:func:`combine` for the lanes ``lanes[:k]`` only (the packed evaluations of
    :func:`packed_rhs`), element by element in the same order of operations, so the same numbers
    bitwise; the other lanes are left as they are."""
    n = y.shape[0]
    first, last = nonzero_span(coef, s)
    a = coef[last] if last >= 0 else 0.0
    jl = last if last >= 0 else 0
    for r in range(k):
        b = lanes[r]
        hb = h[b]
        for i in range(lo, n):
            acc = 0.0
            if first != last:
                acc = coef[first] * K[first, i, b]
                for j in range(first + 1, last):
                    if coef[j] != 0.0:
                        acc += coef[j] * K[j, i, b]
            out[i, b] = y[i, b] + (acc + a * K[jl, i, b]) * hb


@njit(inline="always", refcount=False)
def dense_value(F: FloatArray, y_old: FloatArray, i: int, b: int, x: float) -> float:
    """``Dop853DenseOutput`` at x = (t - t_old) / h for component i of lane b."""
    v = 0.0
    for r in range(INTERPOLATOR_POWER - 1, -1, -1):
        v += F[r, i, b]
        if (INTERPOLATOR_POWER - 1 - r) % 2 == 0:
            v *= x
        else:
            v *= 1.0 - x
    return v + y_old[i, b]


@njit(inline="always", refcount=False)
def running_max(u: FloatArray, n: int, start: float) -> float:
    """max(start, u[0], ..., u[n - 1]) in four independent running maxima (one chain would wait on
    each comparison; the maximum does not depend on the order)."""
    m0 = m1 = m2 = m3 = start
    c = 0
    while c + 4 <= n:
        m0 = u[c] if u[c] > m0 else m0
        m1 = u[c + 1] if u[c + 1] > m1 else m1
        m2 = u[c + 2] if u[c + 2] > m2 else m2
        m3 = u[c + 3] if u[c + 3] > m3 else m3
        c += 4
    while c < n:
        m0 = u[c] if u[c] > m0 else m0
        c += 1
    m0 = m1 if m1 > m0 else m0
    m2 = m3 if m3 > m2 else m2
    return m2 if m2 > m0 else m0


@njit(inline="always", refcount=False)
def out_of_bounds(y: FloatArray, b: int, bound: float) -> bool:
    """A non-finite component, or one beyond ``bound`` in absolute value."""
    n = y.shape[0]
    for i in range(n):
        if not math.isfinite(y[i, b]):
            return True
    for i in range(n):
        if abs(y[i, b]) > bound:
            return True
    return False


@njit(refcount=False)
def mark_out_of_bounds(y: FloatArray, bound: float, flag: BoolArray) -> None:
    """flag[BAD, b]: :func:`out_of_bounds` of every lane at once, lane innermost."""
    n, W = y.shape
    for b in range(W):
        flag[BAD, b] = False
    for i in range(n):
        for b in range(W):
            a = abs(y[i, b])
            flag[BAD, b] |= not ((a <= bound) & (a < math.inf))     # NaN fails both


@njit(inline="always", refcount=False)
def load_segment(q: int, s: int, b: int, P_all: FloatArray, seg_end: FloatArray, P: FloatArray,
                 clock: FloatArray, count: IntArray, flag: BoolArray) -> None:
    """Lane b starts segment s of trajectory q: its parameters, its end, a fresh initial step."""
    n_par, m = P_all.shape[2], P_all.shape[3]
    for p in range(n_par):
        for i in range(m):
            P[p, i, b] = P_all[q, s, p, i]
    count[SEG, b] = s
    clock[T_END, b] = seg_end[q, s]
    flag[FRESH, b] = True
    flag[REJECTED, b] = False
    flag[INIT, b] = True


@njit(refcount=False)
def refill(traj: IntArray, next_q: int, y0_all: FloatArray, P_all: FloatArray, seg_end: FloatArray, t0: float,
           bound: float, y: FloatArray, y_new: FloatArray, P: FloatArray, clock: FloatArray, count: IntArray,
           flag: BoolArray) -> int:
    """Give every free lane the next trajectory of the queue; flag[INIT] and flag[NEW] mark them.

    An initial state that is already out of bounds ends the trajectory ``DIVERGED`` at once.
    """
    n = y.shape[0]
    for b in range(y.shape[1]):
        if count[TRAJ, b] < 0 and next_q < traj.size:
            q = traj[next_q]
            next_q += 1
            count[TRAJ, b] = q
            for i in range(n):
                y[i, b] = y0_all[q, i]
            clock[T, b] = t0
            count[NFEV, b] = 0
            count[NACC, b] = 0
            count[NREJ, b] = 0
            count[FINISH, b] = -1
            load_segment(q, 0, b, P_all, seg_end, P, clock, count, flag)
            flag[NEW, b] = True
            if out_of_bounds(y, b, bound):
                count[FINISH, b] = DIVERGED
                flag[INIT, b] = False
                clock[T_NEW, b] = t0
                for i in range(n):
                    y_new[i, b] = y[i, b]
    return next_q


@njit(inline="always", refcount=False)
def n_active(count: IntArray) -> int:
    busy = 0
    for b in range(count.shape[1]):
        if count[TRAJ, b] >= 0:
            busy += 1
    return busy


@njit(refcount=False)
def initial_step_probe(y: FloatArray, f0: FloatArray, f: FloatArray, y_probe: FloatArray, t_probe: FloatArray,
                       rtol: float, atol: float, clock: FloatArray, count: IntArray, flag: BoolArray) -> None:
    """First half of scipy's ``select_initial_step`` for new lanes: h0 from |y0| and |f0|.

    The interval is the lane's segment, [t, clock[T_END]] (scipy restarted at a breakpoint).
    Keeps f = f0, writes the probe state y0 + h0 f0 at t0 + h0 (the other lanes probe their own
    state), h0 in clock[H_ABS] and d1 = |f0| in clock[D1].
    """
    n = y.shape[0]
    for b in range(y.shape[1]):
        if flag[INIT, b]:
            d0 = 0.0
            d1 = 0.0
            for i in range(n):
                f[i, b] = f0[i, b]
                sc = atol + abs(y[i, b]) * rtol
                d0 += (y[i, b] / sc) ** 2
                d1 += (f0[i, b] / sc) ** 2
            d0 = math.sqrt(d0) / math.sqrt(n)
            d1 = math.sqrt(d1) / math.sqrt(n)
            if d0 < INITIAL_SMALL_NORM or d1 < INITIAL_SMALL_NORM:
                h0 = INITIAL_DEFAULT_STEP
            else:
                h0 = INITIAL_FRACTION * d0 / d1
            interval = abs(clock[T_END, b] - clock[T, b])
            if interval < h0:
                h0 = interval
            clock[H_ABS, b] = h0
            clock[D1, b] = d1
            for i in range(n):
                y_probe[i, b] = y[i, b] + h0 * f[i, b]
            t_probe[b] = clock[T, b] + h0
            count[NFEV, b] += 1
        else:
            for i in range(n):
                y_probe[i, b] = y[i, b]


@njit(refcount=False)
def initial_step_finish(y: FloatArray, f: FloatArray, f1: FloatArray, rtol: float, atol: float,
                        clock: FloatArray, count: IntArray, flag: BoolArray) -> None:
    """Second half of ``select_initial_step``: h1 from the difference quotient d2 = |f1 - f0| / h0."""
    n = y.shape[0]
    for b in range(y.shape[1]):
        if flag[INIT, b]:
            h0 = clock[H_ABS, b]
            d1 = clock[D1, b]
            d2 = 0.0
            for i in range(n):
                sc = atol + abs(y[i, b]) * rtol
                d2 += ((f1[i, b] - f[i, b]) / sc) ** 2
            d2 = math.sqrt(d2) / math.sqrt(n) / h0
            if d1 <= INITIAL_TINY_NORM and d2 <= INITIAL_TINY_NORM:
                h1 = INITIAL_DEFAULT_STEP if not (h0 * INITIAL_SHRINK > INITIAL_DEFAULT_STEP) else h0 * INITIAL_SHRINK
            else:
                dm = d2 if d2 > d1 else d1
                h1 = (INITIAL_FRACTION / dm) ** INITIAL_EXPONENT
            hh = INITIAL_MAX_GROWTH * h0
            if h1 < hh:
                hh = h1
            interval = abs(clock[T_END, b] - clock[T, b])
            if interval < hh:
                hh = interval
            clock[H_ABS, b] = hh
            count[NFEV, b] += 1
            flag[INIT, b] = False


@njit(refcount=False)
def begin_attempts(clock: FloatArray, count: IntArray, flag: BoolArray) -> None:
    """Choose each busy lane's step: at least 10 ulp(t) (else ``FAILED``), clipped onto the end of
    its segment (a breakpoint of its schedule or its t_end)."""
    for b in range(clock.shape[1]):
        clock[H, b] = 0.0
        flag[ACTIVE, b] = False
        if count[TRAJ, b] < 0 or count[FINISH, b] >= 0:
            continue
        if flag[FRESH, b]:
            t = clock[T, b]
            clock[MIN_STEP, b] = MIN_STEP_ULPS * abs(np.nextafter(t, np.inf) - t)
            if clock[H_ABS, b] < clock[MIN_STEP, b]:
                clock[H_ABS, b] = clock[MIN_STEP, b]
            flag[FRESH, b] = False
            flag[REJECTED, b] = False
        if clock[H_ABS, b] < clock[MIN_STEP, b]:
            count[FINISH, b] = FAILED
            continue
        t_new = clock[T, b] + clock[H_ABS, b]
        if t_new - clock[T_END, b] > 0:
            t_new = clock[T_END, b]
        h = t_new - clock[T, b]
        clock[H_ABS, b] = abs(h)
        clock[H, b] = h
        clock[T_NEW, b] = t_new
        flag[ACTIVE, b] = True


@njit(inline="always", refcount=False)
def stage_times(s: int, clock: FloatArray, t_stage: FloatArray) -> None:
    for b in range(clock.shape[1]):
        t_stage[b] = clock[T, b] + C[s] * clock[H, b]


@njit(refcount=False)
def error_sums(y: FloatArray, y_new: FloatArray, K: FloatArray, rtol: float, atol: float,
               clock: FloatArray, e5: FloatArray, e3: FloatArray, Kf: FloatArray, e5f: FloatArray,
               e3f: FloatArray) -> None:
    """Squared scaled norms of the 5th- and 3rd-order error estimates (``_estimate_error_norm``).

    The estimates sum the stages in order, zero coefficients skipped (the same numbers for finite
    stages), in flat passes over ``e5`` and ``e3`` ((n, W) scratch; 15 % faster at 32 lanes than
    element by element); ``Kf``, ``e5f``, ``e3f``: K, e5 and e3 flat (:func:`flat_views`).
    """
    n, W = y.shape
    for b in range(W):
        clock[ERR5, b] = 0.0
        clock[ERR3, b] = 0.0
    nW = n * W
    for q in range(nW):
        e5f[q] = 0.0
        e3f[q] = 0.0
    for j in range(N_STAGES + 1):
        c5 = E5[j]
        c3 = E3[j]
        if c5 == 0.0 and c3 == 0.0:
            continue
        for q in range(nW):
            e5f[q] += c5 * Kf[j, q]
            e3f[q] += c3 * Kf[j, q]
    for i in range(n):
        for b in range(W):
            ay = abs(y[i, b])
            an = abs(y_new[i, b])
            sc = atol + (ay if ay > an else an) * rtol
            r5 = e5[i, b] / sc
            r3 = e3[i, b] / sc
            clock[ERR5, b] += r5 * r5
            clock[ERR3, b] += r3 * r3


@njit(inline="always", refcount=False)
def control_step(b: int, n: int, clock: FloatArray, count: IntArray, flag: BoolArray) -> bool:
    """Accept or reject lane b's attempt and scale its step (scipy's ``DOP853._step_impl``)."""
    count[NFEV, b] += N_STAGES
    n5 = math.sqrt(clock[ERR5, b])
    n3 = math.sqrt(clock[ERR3, b])
    e5n2 = n5 * n5
    e3n2 = n3 * n3
    if e5n2 == 0.0 and e3n2 == 0.0:
        err = 0.0
    else:
        err = abs(clock[H, b]) * e5n2 / math.sqrt((e5n2 + E3_WEIGHT * e3n2) * n)
    if err < 1.0:
        if err == 0.0:
            factor = MAX_FACTOR
        else:
            factor = SAFETY * err ** ERROR_EXPONENT
            if not (factor < MAX_FACTOR):
                factor = MAX_FACTOR
        if flag[REJECTED, b] and not (factor < 1.0):
            factor = 1.0
        clock[H_ABS, b] *= factor
        count[NACC, b] += 1
        return True
    factor = SAFETY * err ** ERROR_EXPONENT
    if not (factor > MIN_FACTOR):
        factor = MIN_FACTOR
    clock[H_ABS, b] *= factor
    flag[REJECTED, b] = True
    count[NREJ, b] += 1
    return False


@njit(fastmath={"contract"}, refcount=False)
def dense_coefficients(h: FloatArray, y: FloatArray, y_new: FloatArray, K: FloatArray, F: FloatArray,
                       n: int, yf: FloatArray, ynf: FloatArray, Kf: FloatArray, Ff: FloatArray) -> None:
    """Coefficients of ``Dop853DenseOutput`` of the first ``n`` state components for every lane
    (stages 13..15 already in K), lane innermost; F_3+r = h sum_j D[r, j] K_j with the sum in
    order and zero coefficients skipped, as scipy's ``h * np.dot(K.T, D.T)`` for finite stages
    (multiply-adds fused, as BLAS may fuse them: only the dense output reads F, and the lattice
    window's cost went down by ~0.007 of a run, 1.203-1.205x against 1.209-1.214x).
    Lanes without a step, and the components past ``n``, get values nobody reads. ``yf``, ``ynf``,
    ``Kf``, ``Ff``: y, y_new, K and F flat, (n W,), (stages, n W) and (7, n W) (:func:`flat_views`).
    One lane (a single trajectory) takes flat loops throughout: indexed (i, b) with b < 1 they do
    not vectorize, and this function was a fifth of the paper-protocol window's cost."""
    W = y.shape[1]
    nW = n * W               # the first n rows: the first n W entries of the flat (C-order) arrays
    if W == 1:
        h0 = h[0]
        F0 = Ff[0]
        F1 = Ff[1]
        F2 = Ff[2]
        K0 = Kf[0]
        K12 = Kf[N_STAGES]
        for q in range(nW):
            dy = ynf[q] - yf[q]
            F0[q] = dy
            F1[q] = h0 * K0[q] - dy
            F2[q] = 2.0 * dy - h0 * (K12[q] + K0[q])
    else:
        for i in range(n):
            for b in range(W):
                dy = y_new[i, b] - y[i, b]
                F[0, i, b] = dy
                F[1, i, b] = h[b] * K[0, i, b] - dy
                F[2, i, b] = 2.0 * dy - h[b] * (K[N_STAGES, i, b] + K[0, i, b])
    # the four rows F_3..F_6 in one pass per stage of D_STAGES (flat, so that the loops vectorize
    # whatever W is); D has one pattern of zeros for every row, so each row sums the same terms as
    # it would alone
    F3 = Ff[3]
    F4 = Ff[4]
    F5 = Ff[5]
    F6 = Ff[6]
    for q in range(nW):
        F3[q] = 0.0
        F4[q] = 0.0
        F5[q] = 0.0
        F6[q] = 0.0
    for j in D_STAGES:
        d0 = D[0, j]
        d1 = D[1, j]
        d2 = D[2, j]
        d3 = D[3, j]
        for q in range(nW):
            k = Kf[j, q]
            F3[q] += d0 * k
            F4[q] += d1 * k
            F5[q] += d2 * k
            F6[q] += d3 * k
    if W == 1:
        h0 = h[0]
        for q in range(nW):
            F3[q] = h0 * F3[q]
            F4[q] = h0 * F4[q]
            F5[q] = h0 * F5[q]
            F6[q] = h0 * F6[q]
    else:
        for i in range(n):
            for b in range(W):
                hb = h[b]
                F[3, i, b] = hb * F[3, i, b]
                F[4, i, b] = hb * F[4, i, b]
                F[5, i, b] = hb * F[5, i, b]
                F[6, i, b] = hb * F[6, i, b]


@njit(fastmath={"contract"}, refcount=False)
def dense_coefficients_lanes(h: FloatArray, y: FloatArray, y_new: FloatArray, K: FloatArray, F: FloatArray,
                             n: int, lanes: IntArray, k: int) -> None:
    """:func:`dense_coefficients` for the lanes ``lanes[:k]`` only, element by element in the same
    order of operations and with the same fused multiply-adds (the same numbers bitwise)."""
    for r in range(k):
        b = lanes[r]
        hb = h[b]
        for i in range(n):
            dy = y_new[i, b] - y[i, b]
            F[0, i, b] = dy
            F[1, i, b] = hb * K[0, i, b] - dy
            F[2, i, b] = 2.0 * dy - hb * (K[N_STAGES, i, b] + K[0, i, b])
            f3 = 0.0
            f4 = 0.0
            f5 = 0.0
            f6 = 0.0
            for j in D_STAGES:
                kj = K[j, i, b]
                f3 += D[0, j] * kj
                f4 += D[1, j] * kj
                f5 += D[2, j] * kj
                f6 += D[3, j] * kj
            F[3, i, b] = hb * f3
            F[4, i, b] = hb * f4
            F[5, i, b] = hb * f5
            F[6, i, b] = hb * f6


@njit(refcount=False)
def velocity_stage(n_q: int, W: int, ysf: FloatArray, kf: FloatArray) -> None:
    """The stage derivative of q in y = [q; q'] (first ``n_q`` rows): q' of the stage state, as the
    right-hand side would return it (it copies q'); the rows of q' are left as they are. ``ysf``,
    ``kf``: the stage state and the stage's K flat (n W,) (:func:`flat_views`), whose first n_q W
    entries are the rows of q (one loop that vectorizes for any W)."""
    m = n_q * W
    for p in range(m):
        kf[p] = ysf[m + p]


#: A step's evaluations go to a packed group when at most one lane in ``PACK_DIVISOR`` needs them
#: (:func:`packed_rhs`): k packed lanes cost about as much as a full group of 4 k (the kernels
#: vectorize over the lanes, and the gather and scatter are strided).
PACK_DIVISOR = 4


@njit(refcount=False)
def pack_lanes(flags: BoolArray, lanes: IntArray) -> int:
    """The lanes whose ``flags`` are set into ``lanes[:k]``; returns k, or -1 when more than
    1 / :data:`PACK_DIVISOR` of the group (or a group of fewer than that many lanes) has them."""
    W = flags.shape[0]
    k = 0
    for b in range(W):
        if flags[b]:
            lanes[k] = b
            k += 1
    return k if PACK_DIVISOR * k <= W else -1


# It returns a view, which needs reference counting when called from Python; inlined into the
# loop, it is compiled with the loop's options (none).
@njit(inline="always")
def pack_parameters(P: FloatArray, lanes: IntArray, k: int, buf: FloatArray) -> FloatArray:
    """The parameters (n_par, m, W) of ``lanes[:k]`` as an (n_par, m, k) array in ``buf``."""
    n_par, m, _ = P.shape
    out = buf[:n_par * m * k].reshape(n_par, m, k)
    for r in range(n_par):
        for i in range(m):
            for j in range(k):
                out[r, i, j] = P[r, i, lanes[j]]
    return out


@njit(refcount=False)
def packed_rhs(rhs: Callable[..., None], lanes: IntArray, k: int, t: FloatArray, y: FloatArray, P_k: FloatArray,
               shared: tuple[Any, ...], scratch: tuple[Any, ...], out: FloatArray, t_buf: FloatArray,
               y_buf: FloatArray, out_buf: FloatArray) -> None:
    """``rhs`` of the lanes ``lanes[:k]`` alone into their columns of ``out`` (the others are left
    as they are): their t and y gathered, ``P_k`` from :func:`pack_parameters`."""
    n = y.shape[0]
    t_k = t_buf[:k]
    y_k = y_buf[:n * k].reshape(n, k)
    out_k = out_buf[:n * k].reshape(n, k)
    for j in range(k):
        t_k[j] = t[lanes[j]]
    for i in range(n):
        for j in range(k):
            y_k[i, j] = y[i, lanes[j]]
    rhs(t_k, y_k, P_k, shared, scratch, out_k)
    for i in range(n):
        for j in range(k):
            out[i, lanes[j]] = out_k[i, j]


@njit(refcount=False)
def accept(y: FloatArray, f: FloatArray, y_new: FloatArray, K: FloatArray, clock: FloatArray,
           flag: BoolArray) -> None:
    """On every lane flag[ACCEPTED]: y <- y_new, f <- f(t_new, y_new) (first same as last),
    t <- t_new; lane innermost, the other lanes written with their own values."""
    n, W = y.shape
    for i in range(n):
        for b in range(W):
            take = flag[ACCEPTED, b]
            y[i, b] = y_new[i, b] if take else y[i, b]
            f[i, b] = K[N_STAGES, i, b] if take else f[i, b]
    for b in range(W):
        if flag[ACCEPTED, b]:
            clock[T, b] = clock[T_NEW, b]
            flag[FRESH, b] = True


@njit(refcount=False)
def check_end(max_steps: int, P_all: FloatArray, seg_end: FloatArray, n_seg: IntArray, P: FloatArray,
              clock: FloatArray, count: IntArray, flag: BoolArray) -> None:
    """At the end of a segment the next one starts (new parameters, a fresh initial step, as scipy
    restarted there); ``NOT_CONVERGED`` at the end of the last; ``FAILED`` after ``max_steps``."""
    for b in range(clock.shape[1]):
        if flag[ACCEPTED, b] and count[FINISH, b] < 0:
            if clock[T, b] - clock[T_END, b] >= 0:
                q = count[TRAJ, b]
                s = count[SEG, b] + 1
                if s < n_seg[q]:
                    load_segment(q, s, b, P_all, seg_end, P, clock, count, flag)
                else:
                    count[FINISH, b] = NOT_CONVERGED
            elif count[NACC, b] >= max_steps:
                count[FINISH, b] = FAILED


@njit(inline="always", refcount=False)
def retire(b: int, t0: float, y: FloatArray, f: FloatArray, y_new: FloatArray, clock: FloatArray,
           count: IntArray, result: tuple[Any, ...]) -> None:
    """Write lane b's trajectory into the batch arrays and free the lane."""
    status, t_out, nfev_out, nacc_out, nrej_out, y_out = result
    n = y.shape[0]
    q = count[TRAJ, b]
    status[q] = count[FINISH, b]
    if count[FINISH, b] == DIVERGED:          # the offending state
        t_out[q] = clock[T_NEW, b]
        for i in range(n):
            y_out[q, i] = y_new[i, b]
    else:
        t_out[q] = clock[T, b]
        for i in range(n):
            y_out[q, i] = y[i, b]
    nfev_out[q] = count[NFEV, b]
    nacc_out[q] = count[NACC, b]
    nrej_out[q] = count[NREJ, b]
    count[TRAJ, b] = -1
    count[FINISH, b] = -1
    for i in range(n):
        y[i, b] = 0.0
        f[i, b] = 0.0
    clock[H_ABS, b] = 0.0
    clock[T, b] = t0


# --- the lane loop: a template, compiled by make_integrator with the plug-ins bound -------------------
def _unbound(*args: Any) -> Any:
    raise RuntimeError("a stepper plug-in was called unbound: compile the loop with make_integrator")


# The plug-in names of the template; make_integrator binds them in the compiled copy's globals.
observe_reset: Callable[..., Any] = _unbound
observe_due: Callable[..., Any] = _unbound
observe_update: Callable[..., Any] = _unbound
observe_retire: Callable[..., Any] = _unbound
event_probes: Callable[..., Any] = _unbound
event_test: Callable[..., Any] = _unbound
event_probe: Callable[..., Any] = _unbound
event_decide: Callable[..., Any] = _unbound


def aligned_zeros(shape: tuple[int, ...], align: int = ALIGN) -> FloatArray:
    """``np.zeros(shape)`` whose data starts on an ``align``-byte boundary. numpy's allocator
    guarantees 16 bytes only, and a lane group read with 32-byte vector loads from an array that
    happens to start off a 32-byte boundary runs ~10 % slower (seen as two speeds from process
    to process); the loop's arrays are therefore aligned."""
    size = int(np.prod(shape))
    block = np.zeros(size + align // 8)
    skip = (-block.ctypes.data % align) // 8
    return block[skip:skip + size].reshape(shape)


def flat_views(y: FloatArray, y_new: FloatArray, y_stage: FloatArray, K: FloatArray, F: FloatArray,
               e5: FloatArray, e3: FloatArray) -> tuple[FloatArray, ...]:
    """The loop's arrays with the lane and component axes merged (numpy views, made once): a
    reshape inside the compiled loop calls a C helper of numba's (~40 ns), and the step's combines,
    error sums and dense coefficients took some 40 of them a step (9 % of a one-lane lattice run)."""
    return (y.reshape(-1), y_new.reshape(-1), y_stage.reshape(-1), K.reshape(K.shape[0], -1),
            F.reshape(F.shape[0], -1), e5.reshape(-1), e3.reshape(-1))


def workspace(n: int, W: int, n_par: int, m: int, n_probes: int) -> tuple[Any, ...]:
    """The lane loop's arrays for a lane group of ``W`` (state n, parameters (n_par, m), the event's
    probes), kept between the calls of :func:`_run_lanes` so that it can return and resume; the
    last two entries are :func:`flat_views` of them and the buffers of :func:`packed_rhs` (lanes,
    t, y, out, parameters)."""
    count = np.zeros((N_COUNT, W), dtype=np.int64)
    count[TRAJ] = -1
    count[FINISH] = -1
    z = aligned_zeros
    y, f, y_new, y_stage, f_a, f_b = (z((n, W)) for _ in range(6))
    K = z((N_STAGES_EXTENDED, n, W))
    F = z((INTERPOLATOR_POWER, n, W))
    return (y, f, y_new, y_stage, f_a, f_b, K, F, z((n_par, m, W)), z((n_probes, n, W)), np.zeros(W),
            np.zeros((N_CLOCK, W)), count, np.zeros((N_FLAG, W), dtype=np.bool_), np.zeros(1, dtype=np.int64),
            flat_views(y, y_new, y_stage, K, F, f_a, f_b),
            (np.zeros(W, dtype=np.int64), np.zeros(W), z((n * W,)), z((n * W,)), z((n_par * m * W,))))


def _run_lanes(rhs: Callable[..., None], traj: IntArray, y0_all: FloatArray, P_all: FloatArray, segments: tuple[Any, ...],
               shared: tuple[Any, ...], scratch: tuple[Any, ...], obs: tuple[Any, ...], ev: tuple[Any, ...],
               settings: tuple[Any, ...], result: tuple[Any, ...], ws: tuple[Any, ...],
               budget: int) -> bool:  # pragma: no cover - runs compiled
    """Integrate the trajectories ``traj`` (indices into the batch) on the lanes of ``ws``.

    ``rhs`` is the right-hand side, a first-class function (:func:`compile_rhs`); ``P_all``
    (B, S, n_par, m): the parameters of each trajectory's segments; ``segments`` =
    (seg_end (B, S), n_seg (B,)): segment s of trajectory q ends at seg_end[q, s], the last one
    at the trajectory's t_end (one segment without a schedule). ``settings`` = (t0, rtol, atol,
    bound, max_steps, n_q), ``n_q`` > 0 where the state is [q; q'] with q of ``n_q`` components and
    the right-hand side returns q' as the derivative of q unchanged (0 otherwise); ``result`` = the batch arrays (status, t, nfev, n_accepted, n_rejected, y),
    written at the trajectories' indices only; ``ws`` = :func:`workspace`, where the loop keeps
    everything between calls. Returns True when every trajectory has ended, False after
    ``budget`` steps of the lane group (call again to go on: the caller checks for Ctrl-C and
    its wall-time budget in between). The names ``observe_*`` and ``event_*`` are the plug-ins
    bound by :func:`make_integrator`.
    """
    t0, rtol, atol, bound, max_steps, n_q = settings
    seg_end, n_seg = segments
    y, f, y_new, y_stage, f_a, f_b, K, F, P, probe_values, t_stage, clock, count, flag, cursor, flat, pack = ws
    lanes, t_buf, y_buf, out_buf, P_buf = pack
    yf, ynf, ysf, Kf, Ff, eaf, ebf = flat
    n = y0_all.shape[1]
    W = y.shape[1]
    next_q = cursor[0]
    steps = 0

    while True:
        if steps >= budget:
            cursor[0] = next_q
            return False
        steps += 1
        next_q = refill(traj, next_q, y0_all, P_all, seg_end, t0, bound, y, y_new, P, clock, count, flag)
        if n_active(count) == 0:
            cursor[0] = next_q
            return True
        any_init = False
        for b in range(W):
            if flag[INIT, b]:
                any_init = True
            if flag[NEW, b]:
                flag[NEW, b] = False
                observe_reset(obs, b, count[TRAJ, b])
        if any_init:
            for b in range(W):
                t_stage[b] = clock[T, b]
            rhs(t_stage, y, P, shared, scratch, f_a)
            initial_step_probe(y, f_a, f, y_stage, t_stage, rtol, atol, clock, count, flag)
            rhs(t_stage, y_stage, P, shared, scratch, f_b)
            initial_step_finish(y, f, f_b, rtol, atol, clock, count, flag)

        # one attempt on every busy lane: 11 stages, y_new, f(t_new, y_new)
        begin_attempts(clock, count, flag)
        h = clock[H]
        for i in range(n):
            for b in range(W):
                K[0, i, b] = f[i, b]
        # combine's integer arguments as int64, never as constants: numba compiles a function
        # once for each constant it is called with (three combines where one serves)
        # the tail of a batch, when few lanes still have a trajectory: their stages on a packed group
        k_busy = pack_lanes(flag[ACTIVE], lanes)
        P_busy = pack_parameters(P, lanes, k_busy, P_buf) if k_busy > 0 else P
        for s in range(1, N_STAGES):
            stage_times(s, clock, t_stage)
            if k_busy > 0:
                combine_lanes(A[s], s, y, K, h, y_stage, np.int64(0), lanes, k_busy)
                packed_rhs(rhs, lanes, k_busy, t_stage, y_stage, P_busy, shared, scratch, K[s], t_buf, y_buf,
                           out_buf)
            else:
                combine(A[s], s, y, K, h, y_stage, np.int64(0), yf, Kf, ysf)
                rhs(t_stage, y_stage, P, shared, scratch, K[s])
        for b in range(W):
            t_stage[b] = clock[T, b] + clock[H, b]
        if k_busy > 0:
            combine_lanes(B, np.int64(N_STAGES), y, K, h, y_new, np.int64(0), lanes, k_busy)
            packed_rhs(rhs, lanes, k_busy, t_stage, y_new, P_busy, shared, scratch, K[N_STAGES], t_buf, y_buf,
                       out_buf)
        else:
            combine(B, np.int64(N_STAGES), y, K, h, y_new, np.int64(0), yf, Kf, ynf)
            rhs(t_stage, y_new, P, shared, scratch, K[N_STAGES])
        error_sums(y, y_new, K, rtol, atol, clock, f_a, f_b, Kf, eaf, ebf)     # f_a, f_b: free until the next start

        n_dense = 0          # leading state components whose dense output an observer reads
        mark_out_of_bounds(y_new, bound, flag)
        for b in range(W):
            flag[ACCEPTED, b] = False
            flag[DENSE, b] = False
            if not flag[ACTIVE, b]:
                continue
            if not control_step(b, n, clock, count, flag):
                continue
            flag[ACCEPTED, b] = True
            if flag[BAD, b]:
                count[FINISH, b] = DIVERGED
                continue
            need = observe_due(obs, b, clock[T, b], clock[T_NEW, b])
            if need > 0:
                flag[DENSE, b] = True
                flag[WIDE, b] = need > n_q        # reads past q: all three stages evaluated
                n_dense = max(n_dense, need)

        # dense output where an observer wants a time inside the step
        if n_dense > 0:
            n_dense = min(n_dense, n)
            # y = [q; q'] with only q read: the last stage enters the dense output of q only
            # through q' of its stage state, so it needs no evaluation
            free_last = n_dense <= n_q
            k_dense = pack_lanes(flag[DENSE], lanes)
            P_dense = pack_parameters(P, lanes, k_dense, P_buf) if k_dense > 0 else P
            for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
                lo = n_q if (free_last and s == N_STAGES_EXTENDED - 1) else 0     # the last: its q' only
                if k_dense > 0:
                    combine_lanes(A[s], s, y, K, h, y_stage, np.int64(lo), lanes, k_dense)
                else:
                    combine(A[s], s, y, K, h, y_stage, np.int64(lo), yf, Kf, ysf)
                if lo > 0:
                    velocity_stage(n_q, W, ysf, Kf[s])
                    continue
                stage_times(s, clock, t_stage)
                if k_dense > 0:
                    packed_rhs(rhs, lanes, k_dense, t_stage, y_stage, P_dense, shared, scratch, K[s], t_buf,
                               y_buf, out_buf)
                else:
                    rhs(t_stage, y_stage, P, shared, scratch, K[s])
            if k_dense > 0:
                dense_coefficients_lanes(h, y, y_new, K, F, n_dense, lanes, k_dense)
            else:
                dense_coefficients(h, y, y_new, K, F, n_dense, yf, ynf, Kf, Ff)
            for b in range(W):
                if flag[DENSE, b]:
                    # what the lane's own observers need, whatever its group evaluated, so that
                    # the count does not depend on the batching
                    count[NFEV, b] += N_STAGES_EXTENDED - N_STAGES - (1 if flag[WIDE, b] else 2)
                    observe_update(obs, b, count[TRAJ, b], clock[T, b], clock[T_NEW, b], F, y)

        accept(y, f, y_new, K, clock, flag)
        any_candidate = False
        for b in range(W):
            flag[CANDIDATE, b] = False
            if flag[ACCEPTED, b] and count[FINISH, b] < 0 and event_test(ev, b, y, f):
                flag[CANDIDATE, b] = True
                any_candidate = True

        # the event's extra evaluations, at the accepted time
        if any_candidate:
            t_now = clock[T]
            for k in range(probe_values.shape[0]):
                for b in range(W):
                    event_probe(ev, k, b, flag[CANDIDATE, b], y, f, y_stage)
                rhs(t_now, y_stage, P, shared, scratch, probe_values[k])
            for b in range(W):
                if flag[CANDIDATE, b]:
                    count[NFEV, b] += probe_values.shape[0]
                    code = event_decide(ev, b, probe_values)
                    if code >= 0:
                        count[FINISH, b] = code

        check_end(max_steps, P_all, seg_end, n_seg, P, clock, count, flag)
        for b in range(W):
            if count[TRAJ, b] >= 0 and count[FINISH, b] >= 0:
                observe_retire(obs, b, count[TRAJ, b])
                retire(b, t0, y, f, y_new, clock, count, result)


# --- compiling the template with its plug-ins --------------------------------------------------------
_PLUGIN_NAMES = ("observe_reset", "observe_due", "observe_update", "observe_retire",
                 "event_probes", "event_test", "event_probe", "event_decide")


def _code_names(code: types.CodeType) -> Iterator[str]:
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _code_names(const)


def compiled_sources(functions: list[Callable[..., Any]]) -> tuple[set[str], set[str]]:
    """The source files and global constants that compiling ``functions`` reads.

    Follows every jitted function reachable through the globals (and the attributes of global
    modules) named in the functions' code; a constant is a global array, number, string or tuple
    they name (numba freezes these at compile time), as ``"module.name=value"``.
    """
    files: set[str] = set()
    constants: set[str] = set()
    seen: set[int] = set()
    stack = list(functions)
    while stack:
        fn = stack.pop()
        py: Any = fn.py_func if is_jitted(fn) else fn
        if id(py) in seen:
            continue
        seen.add(id(py))
        # the code's own file name (inspect.getsourcefile: 6.0 against 3.4 us a function here)
        source = py.__code__.co_filename
        if os.path.isfile(source):
            files.add(source)
        names = set(_code_names(py.__code__))
        for name in names:
            obj: Any = py.__globals__.get(name)
            if is_jitted(obj):
                stack.append(obj)
            elif isinstance(obj, types.ModuleType):
                for attr in names:
                    sub: Any = getattr(obj, attr, None)
                    if is_jitted(sub):
                        stack.append(sub)
            elif isinstance(obj, np.ndarray):
                constants.add(f"{py.__module__}.{name}={obj.dtype}{obj.shape}:{obj.tobytes().hex()}")
            elif isinstance(obj, (bool, int, float, str, tuple)):
                constants.add(f"{py.__module__}.{name}={obj!r}")
    return files, constants


def source_digest(functions: list[Callable[..., Any]]) -> str:
    """SHA-256 of the contents of :func:`compiled_sources` (file contents, not their dates)."""
    files, constants = compiled_sources(functions)
    digest = hashlib.sha256()
    for source in sorted(files):
        with open(source, "rb") as fh:
            digest.update(source.encode() + b"\0" + hashlib.sha256(fh.read()).digest())
    for const in sorted(constants):
        digest.update(const.encode() + b"\0")
    return digest.hexdigest()


def bind_plugins(template: Callable[..., Any], plugins: dict[str, Callable[..., Any]],
                 signature: Any = None, first_class: bool = False,
                 prepare: Callable[[], Any] | None = None) -> Any:
    """:func:`duffing_lattice.jit.njit` of a copy of ``template`` whose globals bind ``plugins``
    (with the C-callable wrapper of a first-class function if ``first_class``).

    The copy's ``__qualname__`` is the template's with :func:`source_digest` of the template and
    the plug-ins appended, so its numba cache files change name whenever anything compiled into it
    changes (see the module docstring). With a ``signature`` (a numba signature) the copy is
    compiled (or loaded from the cache) for it now, and :data:`COMPILING_MESSAGE` is printed first
    when the cache has no entry, and ``prepare`` is called (e.g. to compile what the copy calls
    beforehand, :func:`.compile_plan.precompile`).
    """
    if not isinstance(template, types.FunctionType):
        raise TypeError(f"the template must be a plain Python function, got {template!r}")
    key = hashlib.sha256(source_digest([template, *plugins.values()]).encode())
    for name in sorted(plugins):
        fn = plugins[name]
        py: Any = fn.py_func if is_jitted(fn) else fn
        key.update(f"{name}={py.__module__}.{py.__qualname__}\0".encode())
    scope = dict(template.__globals__)
    scope.update(plugins)
    bound = types.FunctionType(template.__code__, scope, template.__name__, template.__defaults__,
                               template.__closure__)
    bound.__qualname__ = f"{template.__qualname__}_{key.hexdigest()[:20]}"
    bound.__doc__ = template.__doc__
    dispatcher = njit(first_class=first_class, refcount=False)(bound)
    if signature is None:
        return dispatcher
    if cache_exists(dispatcher):
        # as njit(signature) does: compiled (or loaded) for it now, and for no other signature later
        dispatcher.compile(signature)
    else:
        _announce_compiling()
        with compiling():           # no full garbage collections during it (jit.compiling)
            if prepare is not None:
                prepare()
            dispatcher.compile(signature)
    dispatcher.disable_compile()
    return dispatcher


#: The message printed to stderr before a compilation that the on-disk cache cannot spare.
COMPILING_MESSAGE = "compiling kernels (first run only)"


@functools.cache
def _announce_compiling() -> None:
    """Print :data:`COMPILING_MESSAGE` once per process (a first run compiles a loop and kernels)."""
    import sys

    print(COMPILING_MESSAGE, file=sys.stderr, flush=True)


def cache_exists(function: Any) -> bool:
    """Whether numba's on-disk cache holds an entry for this ``njit(cache=True)`` function (a
    dispatcher or the Python function it compiles).

    For a dispatcher, the index file its own cache object names (numba's locators have chosen the
    folder: ``NUMBA_CACHE_DIR``, the ``__pycache__`` beside the source, or a user-wide folder when
    that is not writable); one ``stat``. Otherwise, or where this numba keeps that path elsewhere,
    the index file named after the function's qualified name (``*.nbi``) is looked for in
    ``NUMBA_CACHE_DIR`` (if set) or else the ``__pycache__`` folder beside its source (a folder
    that is not writable: the message may be printed although the cache holds the function, but
    never missed). The digest in the name (:func:`bind_plugins`) makes it specific.
    """
    import glob

    index = getattr(getattr(getattr(function, "_cache", None), "_cache_file", None), "_index_path", None)
    if isinstance(index, str):
        return os.path.exists(index)
    py = function.py_func if is_jitted(function) else function
    name = f"*{py.__qualname__}*.nbi"
    roots: list[str] = []
    if os.environ.get("NUMBA_CACHE_DIR"):          # numba then caches there only
        roots.append(os.environ["NUMBA_CACHE_DIR"])
    else:
        source = inspect.getsourcefile(py)
        if source:
            roots.append(os.path.join(os.path.dirname(source), "__pycache__"))
    return any(glob.glob(os.path.join(root, "**", name), recursive=True) for root in roots)


def arguments_signature(*args: Any) -> Any:
    """The numba signature ``void(typeof(arg) ...)`` of a call with these arguments."""
    from numba import typeof
    from numba.core import types as nb_types

    typed: Callable[[Any], Any] = typeof      # numba carries no annotations
    return nb_types.void(*(typed(a) for a in args))


def type_key(value: Any) -> Any:
    """A cheap hashable stand-in for ``numba.typeof(value)`` of the loop's arguments (arrays by
    dtype, ndim, layout and writeability; tuples element by element; scalars by type), so that a
    call finds its compiled loop without typing every argument again."""
    if isinstance(value, np.ndarray):
        flags = value.flags       # numba's layout rule: C, else F, else A
        layout = "C" if flags.c_contiguous else ("F" if flags.f_contiguous else "A")
        return (value.dtype.str, value.ndim, layout, flags.writeable)
    if isinstance(value, tuple):
        return tuple(type_key(v) for v in value)
    return type(value)


def compile_rhs_for(plugin: Callable[..., Any], *args: Any) -> Any:
    """:func:`compile_rhs` for the types of these example arguments ``(t, y, P, shared, scratch,
    out)`` (the numba signature is built once per combination of types)."""
    key = (plugin, type_key(args))
    fn = _RHS_BY_TYPES.get(key)
    if fn is None:
        fn = _RHS_BY_TYPES[key] = compile_rhs(plugin, arguments_signature(*args))
    return fn


_RHS_BY_TYPES: dict[Any, Any] = {}


@functools.cache
def compile_rhs(plugin: Callable[..., Any], signature: Any) -> Any:
    """The right-hand side ``plugin`` (a plain Python function of ``(t, y, P, shared, scratch,
    out)``), compiled for ``signature`` under a digest name (:func:`bind_plugins`), as the
    first-class function that :func:`_run_lanes` takes as its first argument (once per process)."""
    return bind_plugins(plugin, {}, signature, first_class=True)


class Integrator:
    """The compiled lane loop of one observer and one event, for any right-hand side.

    ``integrator.loop(rhs, *args)`` gives the compiled loop's entry point for the types of these
    arguments; call it as ``loop(rhs, traj, y0_all, P_all, segments, shared, scratch, obs, ev,
    settings, result, ws, budget)`` (see :func:`_run_lanes`), with arguments of those same types
    (it does not type them again), until it returns True; it releases the GIL. ``rhs`` comes from
    :func:`compile_rhs`. The loop is compiled (or loaded from the on-disk
    cache) at the first call with new argument types, for the signature of that call with ``rhs``
    typed as a first-class function: one compiled loop serves every right-hand side of that
    signature, so a model costs the compilation of its own kernel only.
    """

    def __init__(self, observer: Observer, event: Event) -> None:
        self.plugins = dict(zip(_PLUGIN_NAMES, (*observer, *event), strict=True))
        self._signatures: dict[Any, Any] = {}     # type_key of a call -> its numba signature
        self._loops: dict[Any, Any] = {}          # numba signature -> the compiled loop
        self._entries: dict[Any, Any] = {}        # numba signature -> its compiled entry point

    def loop(self, rhs: Any, *args: Any) -> Any:
        """The compiled loop's entry point for ``rhs`` and these arguments' types (compiled, or
        loaded from the cache, at the first such call)."""
        from numba.core import types as nb_types

        (rhs_signature,) = rhs.signatures
        key = (rhs_signature, type_key(args))
        signature = self._signatures.get(key)
        if signature is None:
            rhs_type = nb_types.FunctionType(nb_types.void(*rhs_signature))
            signature = self._signatures[key] = nb_types.boolean(rhs_type, *arguments_signature(*args).args)
        entry = self._entries.get(signature)
        if entry is None:
            # a cold compile compiles the loop's helpers first, leaf first (solvers/compile_plan.py;
            # imported here so that running it as a script finds it not yet imported)
            from .compile_plan import precompile

            loop = self._loops[signature] = bind_plugins(_run_lanes, self.plugins, signature,
                                                         prepare=functools.partial(precompile, signature))
            # The compiled overload's own entry point: called through the dispatcher, each new
            # right-hand side would have every argument typed again and a conversion searched,
            # where this signature is already the call's (built from these arguments' types).
            entry = self._entries[signature] = loop.overloads[signature.args].entry_point
        return entry


@functools.cache
def make_integrator(observer: Observer, event: Event) -> Integrator:
    """The lane loop for this observer and event (one :class:`Integrator` per process).

    At a call whose compiled form the on-disk cache lacks, :data:`COMPILING_MESSAGE` is printed to
    stderr first (the compilation takes seconds; it happens once per install and kernel version).
    """
    return Integrator(observer, event)
