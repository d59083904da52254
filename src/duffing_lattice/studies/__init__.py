"""One module per numerical study of the paper; each registers its :class:`~.base.Study`.

Importing this package imports every study module (plain imports: each module only defines its
config, its study class and registers it), so :data:`~.base.REGISTRY` is complete.
"""

from . import (bifurcation, continuation, disorder_sweep, disorder_toggle, nonlinear_coupling, one_dof, robustness,
               saturation, time_evolution, validation)
from .base import REGISTRY, get_study

#: The studies in the order ``reproduce`` runs them.
STUDIES = ("one-dof", "validation", "disorder-sweep", "time-evolution", "disorder-toggle", "saturation",
           "nonlinear-coupling", "robustness", "continuation", "bifurcation")

__all__ = ["REGISTRY", "STUDIES", "get_study", "bifurcation", "continuation", "disorder_sweep",
           "disorder_toggle", "nonlinear_coupling", "one_dof", "robustness", "saturation", "time_evolution",
           "validation"]

