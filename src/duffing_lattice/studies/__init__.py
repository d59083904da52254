"""One module per numerical study of the paper; each registers a :class:`~.base.Study`."""

import importlib

STUDY_MODULES = ("one_dof", "validation", "disorder_sweep", "time_evolution", "disorder_toggle",
                 "saturation", "nonlinear_coupling", "robustness", "continuation")


def load_all() -> None:
    for m in STUDY_MODULES:
        try:
            importlib.import_module(f"{__name__}.{m}")
        except ModuleNotFoundError as exc:  # a study module not written yet
            if exc.name != f"{__name__}.{m}":
                raise
