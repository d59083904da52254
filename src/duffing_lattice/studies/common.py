"""Pieces several studies share: the regime presets, config checks that need a chain, many steady
states at once and the time-domain sweep of the paper."""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cases import ALTERNATIVES, case_to_chain, merge_case, preset_case
from ..defaults import ATOL, DEFAULT_TERMS, RTOL
from ..errors import NUMERICAL_ERRORS, ParameterError
from ..params import Chain
from ..solvers.run import steady_batch, steady_state, t_max_each
from ..status import Status
from .base import describe

REGIMES = ("hardening", "softening")


def regime_chain(regime: str, case: Mapping[str, Any] | None = None, **overrides: Any) -> Chain:
    """The paper's preset of a regime with case overrides (paper units, see ``cases.py``)."""
    base = preset_case(f"paper-{regime}")
    merged = merge_case(base, dict(case or {}))
    merged = merge_case(merged, overrides)
    return case_to_chain(merged)


def chain_problems(regime: str, case: Mapping[str, Any], settings: Mapping[str, tuple[str, Any]] | None = None,
                   *, amplitude: bool = True, Thetas: Iterable[float] = (), Theta_field: str = "",
                   sets: Mapping[str, str] | None = None, Thetas_set_Theta: bool = True) -> list[tuple[str, str]]:
    """Problems of the chain a study builds, named after the config fields that set them.

    ``settings`` maps a case key to ``(config field, value)``: ``{"Theta": ("Theta_hardening",
    0.336)}``. The lattice parameters come from ``case`` (problems named ``case.KEY``). With
    ``amplitude``, Theta (and every value of ``Thetas``, reported as ``Theta_field``) must avoid
    the singularities of the amplitude equations (``Chain.check_amplitude_chain``).

    A case key that the study sets itself is a problem when ``case`` gives it too (or its
    alternative, Omega for Theta): the study would ignore it and still store it in its config.
    Those keys are the ``settings``' keys, Theta where ``Thetas`` are the study's frequencies
    (unless ``Thetas_set_Theta`` is False: they sweep around the case's Theta, which the study
    also uses), and ``sets`` (case key -> the config field that sets it).
    """
    settings = dict(settings or {})
    names = {key: name for key, (name, _) in settings.items()}
    if "Theta" in names:
        names.setdefault("Omega", names["Theta"])
    owned = {key: name for key, name in names.items() if key != "Omega"}
    if Theta_field and Thetas_set_Theta:
        owned.setdefault("Theta", Theta_field)
    owned.update(sets or {})
    clash = _set_by_study(case, owned)
    if clash:
        return clash

    # the chain's mu comes from the case's f (per site) or else its disorder: name the user's key
    names.setdefault("mu", "case.f" if case.get("f") is not None else "case.disorder")

    def rename(problems: Iterable[tuple[str, str]], theta: str = "") -> list[tuple[str, str]]:
        return [(theta if theta and n in ("Theta", "Omega") else names.get(n, f"case.{n}"), m) for n, m in problems]

    try:
        chain = regime_chain(regime, case, **{k: v for k, (_, v) in settings.items()})
        if amplitude:
            chain.check_amplitude_chain()
    except ParameterError as exc:
        return rename(exc.problems)
    out: list[tuple[str, str]] = []
    for th in Thetas:
        try:
            c = chain.replace(Theta=float(th))
            if amplitude:
                c.check_amplitude_chain()
        except ParameterError as exc:
            out += rename(exc.problems, Theta_field)
    return out


#: Each case key's alternative, both ways (Theta <-> Omega, f0 <-> omega0).
_ALTERNATIVE = {a: b for a, b in ALTERNATIVES} | {b: a for a, b in ALTERNATIVES}


def _set_by_study(case: Mapping[str, Any], owned: Mapping[str, str]) -> list[tuple[str, str]]:
    """``(case.KEY, message)`` for each key of ``owned`` (case key -> the field that sets it) that
    ``case`` gives too, directly or as its alternative (``cases.ALTERNATIVES``)."""
    out = []
    for key, field_name in owned.items():
        for k in (key, _ALTERNATIVE.get(key)):
            if k is not None and k in case and case[k] is not None:
                out.append((f"case.{k}", f"this study sets {key} from its setting {field_name}, so case.{k} would be ignored: "
                                         f"set {field_name} instead"))
    return out


def raise_problems(problems: Sequence[tuple[str, str]]) -> None:
    """Model validators call this: one ParameterError naming every field (each problem once), or nothing."""
    if problems:
        raise ParameterError(list(dict.fromkeys(problems)))


def theta_grid(Theta_range: Sequence[float], n: int) -> np.ndarray:
    """``n`` points over ``[low, high]``."""
    lo, hi = Theta_range
    return np.linspace(lo, hi, n)


@dataclass
class Solved:
    """Steady states of several chains stacked over the first axis: ``values`` holds ``status``
    (int8 Status codes), ``A`` (complex, (B, N)), ``u_amplitude``, ``E_c`` (B, N), ``t_end``,
    ``nfev`` (B,); ``failures`` maps a sample index to why it failed."""

    values: dict[str, np.ndarray]
    failures: dict[int, str] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.values[key]


def _empty(B: int, N: int) -> dict[str, np.ndarray]:
    return {"status": np.empty(B, np.int8), "A": np.empty((B, N), complex), "u_amplitude": np.empty((B, N)),
            "E_c": np.empty((B, N)), "t_end": np.empty(B), "nfev": np.empty(B, np.int64)}


def _batch_key(c: Chain) -> tuple[Any, ...]:
    # what a compiled batch shares (equations.kernels.SHARED_FIELDS); eps and Theta are per trajectory
    return (c.N, c.chi_l, c.chi_nl, c.sign, c.boundary)


def solve_many(chains: Sequence[Chain], *, model: str = "order2", terms: str = DEFAULT_TERMS, A0: Any = "rest",
               t_max: float | Sequence[float | None] | None = None, backend: str = "fast", rtol: float = RTOL,
               atol: float = ATOL, A0s: Sequence[Any] | None = None) -> Solved:
    """Steady states of many chains of one N (``t_max`` one value or one per chain).

    On the fast path, chains that share N, couplings, sign and boundary are integrated as one
    batch (eps, Theta and the per-site arrays may differ: a frequency sweep is one batch) (the compiled DOP853 of ``solvers/batched.py``). A batch that raises one of
    :data:`~.base.NUMERICAL_ERRORS` is run again one chain at a time, so that the failing sample
    is found; a sample that raises one is stored as ``failed`` with the exception's type and
    message. Any other exception is a bug and propagates.
    """
    B = len(chains)
    N = chains[0].N if B else 0
    out = Solved(_empty(B, N))
    a0s = list(A0s) if A0s is not None else [A0] * B
    t_maxs = t_max_each(t_max, B, "chain")
    v = out.values
    done = np.zeros(B, bool)
    if backend == "fast" and model in ("order1", "order2") and B:
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i, c in enumerate(chains):
            groups.setdefault(_batch_key(c), []).append(i)
        for idx in groups.values():
            try:
                run = steady_batch([chains[i] for i in idx], model, A0s=[a0s[i] for i in idx],
                                   t_max=[t_maxs[i] for i in idx], rtol=rtol, atol=atol, terms=terms)
            except NUMERICAL_ERRORS:
                continue  # one at a time below, so that one bad sample stays one
            # the batch's arrays into the rows of its chains (steady_states' result objects skipped)
            v["status"][idx] = [int(st) for st in run.status]
            v["A"][idx], v["u_amplitude"][idx], v["E_c"][idx] = run.A, run.u_amplitude, run.E_c
            v["t_end"][idx] = [raw.t for raw in run.raws]
            v["nfev"][idx] = [raw.nfev for raw in run.raws]
            done[idx] = True
            for i, st, raw in zip(idx, run.status, run.raws, strict=True):
                if st is Status.FAILED:
                    out.failures[i] = f"{st}: {raw.message}"
    for i in np.flatnonzero(~done).tolist():
        try:
            s = steady_state(chains[i], model, A0=a0s[i], t_max=t_maxs[i], terms=terms, backend=backend, rtol=rtol,
                             atol=atol)
        except NUMERICAL_ERRORS as exc:
            v["status"][i] = int(Status.FAILED)
            v["A"][i] = np.nan
            v["u_amplitude"][i] = v["E_c"][i] = v["t_end"][i] = np.nan
            v["nfev"][i] = -1
            out.failures[i] = describe(exc)
            continue
        status = Status.parse(s.status)
        v["status"][i] = int(status)
        if status is Status.FAILED:
            out.failures[i] = f"{status}: {s.message}"
        v["A"][i] = s.A
        v["u_amplitude"][i] = s.u_amplitude
        v["E_c"][i] = s.E_c
        v["t_end"][i] = s.t_end
        v["nfev"][i] = s.nfev
    out.failures = dict(sorted(out.failures.items()))        # in the chains' order, however they were run
    return out


def time_domain_sweep(chains: Sequence[Chain], *, model: str = "order2", terms: str = DEFAULT_TERMS,
                      t_max: float | None = None, backend: str = "fast") -> Solved:
    """Numerical continuation as the paper does it, in the time domain: the first point from rest,
    each next one integrated from the previous point's final state (its basin's neighbour); a point
    that did not converge hands on its state all the same, unless it diverged or failed (then the
    next starts from rest). The algebraic continuation of branches is ``solvers.continuation``."""
    return time_domain_sweeps([chains], model=model, terms=terms, t_max=t_max, backend=backend)[0]


def time_domain_sweeps(branches: Sequence[Sequence[Chain]], *, model: str = "order2", terms: str = DEFAULT_TERMS,
                       t_max: float | Sequence[float | None] | None = None, backend: str = "fast") -> list[Solved]:
    """:func:`time_domain_sweep` of independent branches (up and down, regimes, disorder values) at
    once: point i of every branch is one batch (the branches' chains may differ in Theta, eps and
    the per-site arrays), each started from its own branch's point i - 1. Branches of different N
    run one after the other. ``t_max``: one value, or one per branch. Each branch's result equals
    its own :func:`time_domain_sweep`."""
    t_branch = t_max_each(t_max, len(branches), "branch")
    by_N: dict[int, list[int]] = {}
    for k, br in enumerate(branches):
        if len(br):
            by_N.setdefault(br[0].N, []).append(k)
    outs = [Solved(_empty(len(br), br[0].N if len(br) else 0)) for br in branches]
    for ks in by_N.values():
        A0: dict[int, Any] = {k: "rest" for k in ks}
        for i in range(max(len(branches[k]) for k in ks)):
            live = [k for k in ks if i < len(branches[k])]
            r = solve_many([branches[k][i] for k in live], model=model, terms=terms,
                           t_max=[t_branch[k] for k in live], backend=backend, A0s=[A0[k] for k in live])
            for j, k in enumerate(live):
                for key in outs[k].values:
                    outs[k].values[key][i] = r[key][j]
                if j in r.failures:
                    outs[k].failures[i] = r.failures[j]
                ok = int(r["status"][j]) not in (Status.DIVERGED, Status.FAILED)
                A0[k] = r["A"][j] if ok and np.all(np.isfinite(r["A"][j])) else "rest"
    return outs


def sample_failures(failures: Mapping[int, str], where: Any) -> dict[str, str]:
    """``failures`` of :class:`Solved` keyed by a readable location: ``where(i) -> str``."""
    return {str(where(i)): msg for i, msg in failures.items()}
