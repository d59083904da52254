"""How the package's functions are compiled: ``numba.njit`` with the package's options, once.

Every compiled function is cached on disk, keeps IEEE arithmetic (``fastmath=False`` unless the
function says otherwise, as the window's sums and the dense output's coefficients do), releases
the GIL, and is built without numba's C-callable wrapper. Numba makes that wrapper for every function in case it is passed to compiled
code as a first-class function value; here only the lane loop's right-hand sides are
(:func:`duffing_lattice.solvers.stepper.compile_rhs` asks for it with ``first_class=True``).
The Python entry point stays, so every function can still be called, and tested, from Python.
Leaving the wrapper out of the others saves about a tenth of a first compilation (README,
"Speed"). ``no_cfunc_wrapper`` is one of the target options ``numba.njit`` takes, though numba's
documentation does not list it; tests/test_batched.py checks that this numba accepts it, and the
Python and first-class calls. The lane loop, its plug-ins and the kernels are also compiled
without reference counting (``refcount=False``, numba's ``_nrt`` option, likewise checked there).
A compilation that the on-disk cache cannot spare runs under :func:`compiling` (no full garbage
collections meanwhile).
"""

from __future__ import annotations

import contextlib
import gc
import threading
from typing import Any, Iterator

import numba

#: The options of every compiled function of the package (a function may add or override one).
OPTIONS: dict[str, Any] = {"cache": True, "fastmath": False, "nogil": True}


def njit(*args: Any, first_class: bool = False, refcount: bool = True, **options: Any) -> Any:
    """``numba.njit`` with :data:`OPTIONS`, unless ``first_class`` no C-callable wrapper, and
    with ``refcount=False`` no reference counting.

    Used as ``@njit``, ``@njit(inline="always")`` or ``njit(signature, first_class=True)(f)``,
    as numba's own.

    ``refcount=False`` (numba's ``_nrt=False``) is for the lane loop, its plug-ins and the
    kernels: they allocate nothing (their workspace comes from Python), yet numba counted a
    reference to every array argument at each call, an atomic increment and decrement each
    (``NRT_incref`` / ``NRT_decref`` took 14 % of a one-lane lattice run in perf, and no longer
    appear in its profile). Numba refuses to compile such a function if it allocates or returns
    an array it was not given, so the flag cannot hide a leak (tests/test_batched.py checks both
    and that the compiled code has no reference counting)."""
    extra = {} if refcount else {"_nrt": False}
    return numba.njit(*args, **{**OPTIONS, "no_cfunc_wrapper": not first_class, **extra, **options})


#: The oldest generation's threshold while :func:`compiling` is active (Python stores it as a C
#: int; no count of young collections reaches it).
NO_FULL_COLLECTIONS = 2**31 - 1
_collector_lock = threading.Lock()
_collector_users = 0
_collector_saved: tuple[int, int, int] | None = None


@contextlib.contextmanager
def compiling() -> Iterator[None]:
    """Python's full (oldest-generation) garbage collections paused for the duration of a numba
    compilation; the caller's thresholds are put back afterwards, also when it raises.

    Why: numba's compiler keeps hundreds of thousands of objects alive, and every full collection
    walks them all. In a first lattice + order-2 call with an empty cache, 14 full collections
    took 1.9 s (timed with ``gc.callbacks``); without them the bench's first call took 23.86 /
    22.68 / 23.04 s against 25.32 / 25.22 / 23.74 s (README, "Speed"). Young collections still
    run, so the cyclic garbage of the compiler is still freed as it dies; what survives them
    waits for the next full collection (peak memory 383-384 MB against 309-311 MB). Used only
    around a compilation that the on-disk cache cannot spare
    (:func:`duffing_lattice.solvers.stepper.bind_plugins`); nested and concurrent uses share one
    pause, and the last one out restores the thresholds of the first.
    """
    global _collector_users, _collector_saved
    with _collector_lock:
        if _collector_users == 0:
            _collector_saved = gc.get_threshold()
            g0, g1, _ = _collector_saved
            gc.set_threshold(g0, g1, NO_FULL_COLLECTIONS)
        _collector_users += 1
    try:
        yield
    finally:
        with _collector_lock:
            _collector_users -= 1
            if _collector_users == 0 and _collector_saved is not None:
                gc.set_threshold(*_collector_saved)
                _collector_saved = None
