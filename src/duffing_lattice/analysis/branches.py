"""The lattice's branches against the amplitude equations': overlay data and fold accuracy.

* :func:`overlay`: the branch of the 3 Theta amplitude at the disordered site against Theta for
  the order-1 and order-2 amplitude equations (``solvers.continuation``, amplitude |c_3| = 2 |A|
  of Eq. "solu_1DOF") and for the full lattice (``solvers.lattice_continuation``, |c_3| of the
  periodic orbit), unstable parts included, and the fold positions of each.
* :func:`fold_accuracy`: a fold of order 1, order 2 and the lattice as eps decreases with the
  eps-scaled parameters (zeta_eps, mu, K, chi_l, sigma) fixed, and the fitted orders of the
  amplitude equations' errors in sigma = (3 Theta - 1) / eps.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from ..errors import ParameterError
from ..params import Chain
from ..solvers.continuation import continuation
from ..solvers.lattice_continuation import initial_orbit, lattice_branch

__all__ = ["overlay", "fold_table", "fold_accuracy"]


def overlay(chain: Chain, start: float, stop: float, *, ds_lattice: float = 1e-2, ds_max_lattice: float = 0.2,
            max_points: int = 600) -> dict[str, Any]:
    """Branches of the 3 Theta amplitude at the disordered site of order 1, order 2 and the lattice.

    Returns
    -------
    dict
        ``{"order1": {...}, "order2": {...}, "lattice": {...}, "site": int}``, each model a dict of
        arrays ``Theta`` (M,), ``amplitude3`` (M,), ``stable`` (M,) bool, ``folds`` (list of Theta),
        and the model's special points (``special``: list of (kind, Theta)).
    """
    site = chain.disordered_site
    out: dict[str, Any] = {"site": site}
    # order 2 from the time-domain steady state at the start (the paper's protocol); order 1 and
    # the lattice from that state (Newton from rest can miss the resonant branch)
    br2 = continuation(chain, "Theta", start, stop, model="order2", ds=1e-2, A0=None, max_points=max_points,
                       save_states=True)
    if br2.states is None or len(br2) == 0:
        raise ParameterError([("chain", f"no order-2 start at Theta = {start}: {br2.message}")])
    A_start = br2.states[0]
    br1 = continuation(chain, "Theta", start, stop, model="order1", ds=1e-2, A0=None, max_points=max_points)
    if len(br1) == 0:
        br1 = continuation(chain, "Theta", start, stop, model="order1", ds=1e-2, A0=A_start, max_points=max_points)
    for model, br in (("order1", br1), ("order2", br2)):
        out[model] = dict(Theta=np.array(br.p), amplitude3=2.0 * np.abs(br.A_site), stable=np.array(br.stable),
                          folds=[s.param for s in br.folds],
                          special=[(s.kind, s.param) for s in br.special_points], status=str(br.status))
    lb = lattice_branch(chain, start, stop, A0=A_start, ds=ds_lattice, ds_max=ds_max_lattice, max_points=max_points)
    out["lattice"] = dict(Theta=lb.Theta, amplitude3=lb.amplitude3, stable=lb.n_unstable == 0,
                          folds=[s.param for s in lb.folds],
                          special=[(s.kind, s.param) for s in lb.special_points], status=str(lb.status),
                          wall_s=lb.wall_s)
    return out


def fold_table(data: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows (model, fold index, Theta) of the folds of :func:`overlay`'s data, sorted by Theta."""
    rows = []
    for model in ("order1", "order2", "lattice"):
        for k, th in enumerate(sorted(data[model]["folds"])):
            rows.append(dict(model=model, fold=k, Theta=float(th)))
    return rows


def _upper_fold(chain: Chain, model: str, start: float, stop: float) -> tuple[float, Any]:
    br = continuation(chain, "Theta", start, stop, model=model, ds=1e-2, A0=None, max_points=600,
                      save_states=True)
    if not br.folds:
        raise ParameterError([("chain", f"no fold of the {model} branch in [{start}, {stop}]")])
    first = br.folds[0]                        # the first fold met going up: the end of the upper branch
    return first.param, br


def fold_accuracy(base: Chain, eps_values: Sequence[float], *, sigma_start: float = 0.8,
                  sigma_stop: float = 2.0, margin_sigma: float = 0.05) -> dict[str, np.ndarray]:
    """The first fold met going up in Theta (the end of the resonant branch) of order 1, order 2 and
    the lattice, for each eps, with zeta_eps, mu, K, chi_l and sigma fixed (Theta = (1 + eps sigma) / 3).

    The lattice is continued from sigma_f2 - margin_sigma (the order-2 fold minus a margin, state
    reconstructed from order 2) until it has passed its fold.

    Returns
    -------
    dict of arrays (one entry per eps): ``eps``, ``sigma1``, ``sigma2``, ``sigmaL`` (fold in
    sigma), ``Theta1``, ``Theta2``, ``ThetaL``, ``err1``, ``err2`` (|sigma_model - sigma_L|), and
    the fitted orders ``order1``, ``order2`` (slopes of log err against log eps, arrays of one).
    """
    rows: dict[str, list[float]] = {k: [] for k in ("eps", "sigma1", "sigma2", "sigmaL", "Theta1", "Theta2", "ThetaL")}
    for eps in eps_values:
        c = base.replace(eps=float(eps), Theta=(1.0 + eps * sigma_start) / 3.0)
        start, stop = (1.0 + eps * sigma_start) / 3.0, (1.0 + eps * sigma_stop) / 3.0
        th1, _ = _upper_fold(c, "order1", start, stop)
        th2, br2 = _upper_fold(c, "order2", start, stop)
        s_l = (3.0 * th2 - 1.0) / eps - margin_sigma
        th_s = (1.0 + eps * s_l) / 3.0
        upto = br2.folds[0].index + 1          # the points before the first fold: the upper branch
        below = np.flatnonzero(br2.p[:upto] <= th_s)
        i = int(below[-1]) if below.size else 0
        cs = c.replace(Theta=float(br2.p[i]))
        y0 = initial_orbit(cs, br2.states[i])
        # up through the fold; coming back below the start ends the branch
        lb = lattice_branch(c, float(br2.p[i]), stop, y0=y0, ds=2e-3, ds_max=0.05, max_points=200)
        if not lb.folds:
            raise ParameterError([("chain", f"the lattice branch found no fold at eps = {eps} ({lb.message})")])
        thl = lb.folds[0].param
        rows["eps"].append(float(eps))
        for key, th in (("1", th1), ("2", th2), ("L", thl)):
            rows["Theta" + key].append(th)
            rows["sigma" + key].append((3.0 * th - 1.0) / eps)
    out = {k: np.array(v) for k, v in rows.items()}
    out["err1"] = np.abs(out["sigma1"] - out["sigmaL"])
    out["err2"] = np.abs(out["sigma2"] - out["sigmaL"])
    le = np.log(out["eps"])
    out["order1"] = np.array([np.polyfit(le, np.log(out["err1"]), 1)[0]])
    out["order2"] = np.array([np.polyfit(le, np.log(out["err2"]), 1)[0]])
    return out
