"""One module per numerical study of the paper; each registers its :class:`~.base.Study`.

Importing this package imports every study module (plain imports: each module only defines its
config, its study class and registers it), so :data:`~.base.REGISTRY` is complete.
"""

from . import (bifurcation, continuation, disorder_sweep, disorder_toggle, nonlinear_coupling, one_dof, robustness,
               saturation, time_evolution, validation)
from .base import REGISTRY, get_study

#: The studies in the order ``reproduce`` runs them: continuation before disorder-sweep, so that
#: the sweep figures (Figs. "Prova_de_soliton", "prova_de_solitonIMPpos") overlay its branches.
STUDIES = ("one-dof", "validation", "continuation", "disorder-sweep", "time-evolution", "disorder-toggle",
           "saturation", "nonlinear-coupling", "robustness", "bifurcation")

__all__ = ["REGISTRY", "STUDIES", "get_study", "bifurcation", "continuation", "disorder_sweep",
           "disorder_toggle", "nonlinear_coupling", "one_dof", "robustness", "saturation", "time_evolution",
           "validation"]

