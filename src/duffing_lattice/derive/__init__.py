"""Symbolic multiple-scales derivation of the amplitude equations and its check against the paper.

* :mod:`.engine` -- the SymPy derivation (``derive``, ``derivation``, ``write_all`` in codegen);
* :mod:`.check` -- term-by-term comparison with the printed equations (``check_terms``);
* :mod:`.paper` -- the paper's printed terms and the lattice equation, written once (term tables);
* :mod:`.codegen` -- every generated module from those tables and the engine's derivation
  (``python -m duffing_lattice.derive.codegen``): ``equations/derived.py``, ``printed.py``,
  ``compiled.py`` (numba kernels), ``jacobians.py`` (Wirtinger partials), ``lattice_terms.py``;
  :mod:`.resonances` writes ``equations/resonances_generated.py``.

Importing this package does not import SymPy; ``engine`` and ``check`` do.
"""

from __future__ import annotations

from typing import Any

__all__ = ["check_terms", "derive", "write_all", "G1_derived", "G2_derived"]


def __getattr__(name: str) -> Any:
    if name in ("derive", "derivation"):
        from . import engine
        return getattr(engine, name)
    if name in ("write_all", "generated_sources"):
        from . import codegen
        return getattr(codegen, name)
    if name in ("check_terms", "missing_terms"):
        from . import check
        return getattr(check, name)
    if name in ("G1_derived", "G2_derived", "P_field"):
        from ..equations import derived
        return getattr(derived, name)
    raise AttributeError(name)
