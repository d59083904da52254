"""Symbolic multiple-scales derivation of the amplitude equations and its check against the paper.

* :mod:`.engine` -- the SymPy derivation (``derive``, ``derivation``, ``write_generated``);
* :mod:`.check` -- term-by-term comparison with the printed equations (``check_terms``);
* :mod:`duffing_lattice.equations.derived` -- the generated plain-numpy ``G1_derived`` / ``G2_derived``.

Importing this package does not import SymPy; ``engine`` and ``check`` do.
"""

from __future__ import annotations

__all__ = ["check_terms", "derive", "write_generated", "G1_derived", "G2_derived"]


def __getattr__(name):
    if name in ("derive", "derivation", "write_generated", "generated_source"):
        from . import engine
        return getattr(engine, name)
    if name in ("check_terms", "missing_terms"):
        from . import check
        return getattr(check, name)
    if name in ("G1_derived", "G2_derived", "P_field"):
        from ..equations import derived
        return getattr(derived, name)
    raise AttributeError(name)
