"""Defaults shared by every layer: one home for each number that more than one module uses.

Everything here is a plain constant; the modules that use a value import it from here, so that a
default is changed in one place. (Study defaults are the paper's caption values and live in each
study's config.)
"""

from __future__ import annotations

#: Order-2 secular terms used unless a caller asks otherwise: ``"derived"`` (the SymPy
#: derivation, O(eps^2)-accurate) or ``"paper"`` (Tables "auxiliares_sec_2" as printed).
DEFAULT_TERMS = "derived"
TERMS = ("derived", "paper")

#: Divergence bounds on max|y| (dimensionless): far above any weakly nonlinear state.
LATTICE_BOUND = 1e3
AMPLITUDE_BOUND = 1e2

#: The paper's protocol: 500 forcing periods, the first 200 discarded, 1000 samples per period.
PERIODS = 500
DISCARD = 200
SAMPLES_PER_PERIOD = 1000

#: Fraction of a run, at its end, from which a run that never met the criterion is labelled
#: (periodic / irregular / not_converged).
LATE_FRACTION = 0.3

#: Eq. "critério de regime permanente": max_n |dA_n/dt| < TOL_D1 and max_n |d2A_n/dt2| < TOL_D2.
TOL_D1 = 1e-7
TOL_D2 = 1e-8
#: Relative step of the central difference that estimates d2A/dt2 along the flow.
FD_REL = 1e-6

#: Integration tolerances of the paper's runs.
RTOL = 1e-6
ATOL = 1e-8
