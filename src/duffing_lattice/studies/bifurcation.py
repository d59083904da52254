"""Beyond the paper's sweeps (issue 15): the lattice's own branches against the amplitude
equations', branch points and branch switching, two-parameter fold / Hopf curves, the accuracy of
the folds against eps, and the coexisting steady states. None of this is in the paper.

Parts (each a task, or one task per item, storing its own region):

* ``overlay``: per regime, the branches of the 3 Theta amplitude at the impurity against Theta of
  order 1, order 2 (``solvers.continuation``, |c_3| = 2 |A|, Eq. "solu_1DOF") and the full lattice
  (Eq. "Eq mec normalizada", periodic orbits by shooting, ``solvers.lattice_continuation``), with
  stability and the fold positions (``analysis.branches.overlay``);
* ``branch_points``: the hardening branch's branch points (null vectors symmetric or
  antisymmetric about the impurity: ``solvers.bifurcation.analyse_branch_point``) and the
  asymmetric branch switched onto at the first (``switch_branch``);
* ``fold_curves``: the first fold of the hardening branch continued in (Theta, mu at the
  impurity), (Theta, K), (Theta, chi_l), and the first Hopf point of the softening branch in
  (Theta, K) (``fold_curve`` / ``hopf_curve``, both directions of the second parameter);
* ``fold_accuracy``: the fold of order 1, order 2 and the lattice as eps decreases (an N = 5
  chain, eps-scaled parameters fixed) and the fitted orders (``analysis.branches.fold_accuracy``);
* ``coexistence``: at each Theta of the softening preset, the coexisting steady states (deflated
  Newton seeded by time integration from random starts), stable ones and stable localized ones
  (``analysis.coexistence.coexistence_scan``).

``quick`` is a coarse N = 5 version (labelled quick in the store): it checks the pipeline, not
the physics of the paper's N = 41 presets.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
import xarray as xr
from pydantic import Field, Strict, model_validator

from ..analysis.branches import fold_accuracy, overlay
from ..analysis.coexistence import coexistence_scan
from ..cases import preset
from ..equations.state import split_complex
from ..errors import NUMERICAL_ERRORS, ParameterError
from ..params import Chain
from ..solvers.bifurcation import (analyse_branch_point, fold_curve, hopf_curve, mirror_map, symmetry_bases,
                                   switch_branch)
from ..solvers.continuation import continuation
from ..status import Status
from .base import Study, Task, TaskResult, Var, describe, register, status_var
from .fields import Distinct, NonEmpty, NonNegInt, PosInt, Positive, Regimes, StudyConfig, ThetaRange

MODELS = ("order1", "order2", "lattice")
Part = Literal["overlay", "branch_points", "fold_curves", "fold_accuracy", "coexistence"]
PARTS: tuple[Part, ...] = ("overlay", "branch_points", "fold_curves", "fold_accuracy", "coexistence")
#: Codes of ``BranchPointAnalysis.kind`` / ``.symmetry`` as stored.
BP_KINDS = {"fold": 0, "pitchfork": 1, "transcritical": 2}
SYMMETRIES = {"symmetric": 0, "antisymmetric": 1, "mixed": 2, "none": 3}
#: (regime, kind, second parameter) of each two-parameter curve, and its default bounds.
Curve = Literal["hardening:fold:mu", "hardening:fold:K", "hardening:fold:chi_l", "softening:hopf:K"]
CURVE_BOUNDS = {"mu": (-8.0, -2.0), "K": (1.2, 1.6), "chi_l": (2.0, 3.0)}
MAX_FOLDS = 8
MAX_BP = 4

Eps = Annotated[float, Strict(), Field(gt=0.0, lt=0.1)]


class BifurcationConfig(StudyConfig):
    """Settings of the bifurcation study (defaults: the paper's presets, N = 41)."""

    parts: Annotated[tuple[Part, ...], NonEmpty, Distinct] = PARTS
    regimes: Regimes = ("hardening", "softening")
    N: PosInt = 41
    Theta_range_hardening: ThetaRange = (0.336, 0.345)
    Theta_range_softening: ThetaRange = (0.312, 0.330)
    max_points: Annotated[int, Strict(), Field(ge=10)] = 600
    ds_lattice: Positive = 1e-2
    ds_max_lattice: Positive = 0.2
    #: Branch switching at the first branch point: Theta bounds of the switched branch.
    switch_bounds: ThetaRange = (0.3415, 0.3422)
    switch_points: Annotated[int, Strict(), Field(ge=2)] = 300
    curves: Annotated[tuple[Curve, ...], NonEmpty, Distinct] = ("hardening:fold:mu", "hardening:fold:K",
                                                                "hardening:fold:chi_l", "softening:hopf:K")
    curve_points: Annotated[int, Strict(), Field(ge=2)] = 80
    hopf_K_bounds: ThetaRange = (1.0, 2.0)
    accuracy_N: PosInt = 5
    accuracy_eps: Annotated[tuple[Eps, ...], Field(min_length=2), Distinct] = (0.02, 0.01, 0.005, 0.0025)
    accuracy_sigma: ThetaRange = (0.8, 5.0)
    coexistence_Thetas: Annotated[tuple[Positive, ...], NonEmpty, Distinct] = tuple(
        float(x) for x in np.round(np.linspace(0.312, 0.328, 9), 4))
    coexistence_random: PosInt = 16
    coexistence_deflation_random: NonNegInt = 8
    coexistence_attempts: PosInt = 80
    seed: NonNegInt = 20261215

    QUICK = MappingProxyType({
        "N": 5, "regimes": ["hardening"], "parts": ["overlay", "fold_curves", "coexistence"],
        "Theta_range_hardening": [0.336, 0.3425], "max_points": 120, "ds_lattice": 0.05, "ds_max_lattice": 0.4,
        "curves": ["hardening:fold:K"], "curve_points": 8, "coexistence_Thetas": [0.336],
        "coexistence_random": 2, "coexistence_deflation_random": 1, "coexistence_attempts": 6})

    @model_validator(mode="after")
    def _check(self) -> BifurcationConfig:
        p: list[tuple[str, str]] = []
        if "branch_points" in self.parts and "hardening" not in self.regimes:
            p.append(("parts", "branch_points needs the hardening regime in regimes"))
        if "coexistence" in self.parts and not ({"softening", "hardening"} & set(self.regimes)):
            p.append(("regimes", "coexistence needs a regime"))
        if p:
            raise ParameterError(p)
        return self

    @property
    def coexistence_regime(self) -> str:
        """The softening preset (the paper's hysteresis), or the only regime asked for."""
        return "softening" if "softening" in self.regimes else self.regimes[0]


def regime_preset(cfg: BifurcationConfig, regime: str) -> Chain:
    """The paper's preset of a regime with cfg.N sites."""
    return preset(f"paper-{regime}", N=cfg.N)


def _pad(x: Any, n: int, fill: float = np.nan, dtype: Any = float) -> np.ndarray:
    a = np.asarray(x, dtype=dtype).reshape(-1)[:n]
    return np.concatenate([a, np.full(n - a.size, fill, dtype=dtype)])


@register
class Bifurcation(Study[BifurcationConfig]):
    name = "bifurcation"
    title = ("Beyond the paper: lattice branches against the amplitude equations, branch points, "
             "two-parameter fold curves, fold accuracy and coexisting states")
    Config = BifurcationConfig

    # -- layout -----------------------------------------------------------------------------
    def layout(self, cfg: BifurcationConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        M, C = cfg.max_points, 2 * cfg.curve_points
        coords = {"regime": np.array(cfg.regimes), "model": np.array(MODELS), "point": np.arange(M),
                  "fold": np.arange(MAX_FOLDS), "bp": np.arange(MAX_BP), "switch_point": np.arange(cfg.switch_points),
                  "curve": np.array(cfg.curves), "curve_point": np.arange(C), "eps": np.array(cfg.accuracy_eps),
                  "coexistence_Theta": np.array(cfg.coexistence_Thetas)}
        ov, bp, sw = ("regime", "model", "point"), ("bp",), ("switch_point",)
        cv, ac, cx = ("curve", "curve_point"), ("eps",), ("coexistence_Theta",)
        f = np.float64
        v = {
            "branch_status": status_var(("regime", "model")),
            "branch_Theta": Var(ov, f, {"long_name": "Omega / omega0 along the branch"}),
            "branch_amplitude3": Var(ov, f, {"long_name": "|u_n at 3 Theta| at the impurity (|c_3| = 2 |A|)"}),
            "branch_stable": Var(ov, np.int8, {"long_name": "stable (1), unstable (0), no point (-1)"}),
            "fold_Theta": Var(("regime", "model", "fold"), f, {"long_name": "Theta of the folds (NaN: none)"}),
            "bp_status": status_var(()),
            "bp_Theta": Var(bp, f, {"long_name": "Theta of the branch point (NaN: none)"}),
            "bp_kind": Var(bp, np.int64, {"long_name": "0 fold, 1 pitchfork, 2 transcritical (-1: none)",
                                          "flag_values": list(BP_KINDS.values()), "flag_meanings": " ".join(BP_KINDS)}),
            "bp_symmetry": Var(bp, np.int64, {"long_name": "null vector about the impurity (-1: none)",
                                              "flag_values": list(SYMMETRIES.values()),
                                              "flag_meanings": " ".join(SYMMETRIES)}),
            "bp_parity_phi": Var(bp, f, {"long_name": "parity of the right null vector (+1 symmetric, -1 antisymmetric)"}),
            "bp_parity_psi": Var(bp, f, {"long_name": "parity of the left null vector"}),
            "bp_psi_Fp": Var(bp, f, {"long_name": "psi . F_p / |F_p| (0 at a branch point)"}),
            "bp_fold_test": Var(bp, f, {"long_name": "fold test function at the point"}),
            "switch_status": status_var(()),
            "switch_Theta": Var(sw, f, {"long_name": "Theta along the switched (asymmetric) branch"}),
            "switch_amplitude3": Var(sw, f, {"long_name": "|c_3| at the impurity on the switched branch"}),
            "switch_asymmetry": Var(sw, f, {"long_name": "|antisymmetric part| / |state| on the switched branch"}),
            "switch_n_unstable": Var(sw, np.int64, {"long_name": "unstable eigenvalues (-1: no point)"}),
            "curve_status": status_var(("curve",)),
            "curve_p1": Var(cv, f, {"long_name": "Theta on the two-parameter curve"}),
            "curve_p2": Var(cv, f, {"long_name": "the second parameter on the curve"}),
            "curve_max_abs_A": Var(cv, f, {"long_name": "max_n |A_n| on the curve"}),
            "accuracy_status": status_var(()),
            "accuracy_sigma1": Var(ac, f, {"long_name": "fold sigma = (3 Theta - 1)/eps, order 1"}),
            "accuracy_sigma2": Var(ac, f, {"long_name": "fold sigma, order 2"}),
            "accuracy_sigmaL": Var(ac, f, {"long_name": "fold sigma, lattice"}),
            "coexistence_status": status_var(cx),
            "n_states": Var(cx, np.int64, {"long_name": "coexisting steady states found"}),
            "n_stable": Var(cx, np.int64, {"long_name": "stable steady states"}),
            "n_stable_localized": Var(cx, np.int64, {"long_name": "stable localized states (soliton at the impurity)"}),
            "n_time_domain": Var(cx, np.int64, {"long_name": "distinct end states of the random-start integrations"}),
            "time_domain_matched": Var(cx, np.int64, {"long_name": "of those, found by Newton / deflation"}),
        }
        return coords, v

    OVERLAY_VARS = ("branch_status", "branch_Theta", "branch_amplitude3", "branch_stable", "fold_Theta")
    BP_VARS = ("bp_status", "bp_Theta", "bp_kind", "bp_symmetry", "bp_parity_phi", "bp_parity_psi", "bp_psi_Fp",
               "bp_fold_test", "switch_status", "switch_Theta", "switch_amplitude3", "switch_asymmetry",
               "switch_n_unstable")
    CURVE_VARS = ("curve_status", "curve_p1", "curve_p2", "curve_max_abs_A")
    ACCURACY_VARS = ("accuracy_status", "accuracy_sigma1", "accuracy_sigma2", "accuracy_sigmaL")
    COEX_VARS = ("coexistence_status", "n_states", "n_stable", "n_stable_localized", "n_time_domain",
                 "time_domain_matched")

    def tasks(self, cfg: BifurcationConfig) -> list[Task]:
        out: list[Task] = []

        def add(region: dict[str, tuple[int, int]], payload: dict[str, Any], writes: tuple[str, ...]) -> None:
            out.append(Task(len(out), region, payload, writes))

        # The costly parts first, so that a process pool starts them early.
        if "overlay" in cfg.parts:
            for i, _ in enumerate(cfg.regimes):
                add({"regime": (i, i + 1)}, {"kind": "overlay"}, self.OVERLAY_VARS)
        if "fold_accuracy" in cfg.parts:
            add({}, {"kind": "fold_accuracy"}, self.ACCURACY_VARS)
        if "branch_points" in cfg.parts:
            add({}, {"kind": "branch_points"}, self.BP_VARS)
        if "fold_curves" in cfg.parts:
            for i, _ in enumerate(cfg.curves):
                add({"curve": (i, i + 1)}, {"kind": "curve"}, self.CURVE_VARS)
        if "coexistence" in cfg.parts:
            for i, _ in enumerate(cfg.coexistence_Thetas):
                add({"coexistence_Theta": (i, i + 1)}, {"kind": "coexistence"}, self.COEX_VARS)
        return out

    # -- compute ----------------------------------------------------------------------------
    def compute(self, cfg: BifurcationConfig, task: Task) -> TaskResult:
        kind = task.payload["kind"]
        return {"overlay": self._overlay, "fold_accuracy": self._accuracy, "branch_points": self._branch_points,
                "curve": self._curve, "coexistence": self._coexistence}[kind](cfg, task)

    def _overlay(self, cfg: BifurcationConfig, task: Task) -> TaskResult:
        regime = cfg.regimes[task.region["regime"][0]]
        lo, hi = getattr(cfg, f"Theta_range_{regime}")
        M = cfg.max_points
        data = overlay(regime_preset(cfg, regime), lo, hi, ds_lattice=cfg.ds_lattice, ds_max_lattice=cfg.ds_max_lattice,
                       max_points=M)
        st = np.zeros((1, 3), np.int8)
        Th, amp = np.full((1, 3, M), np.nan), np.full((1, 3, M), np.nan)
        stable = np.full((1, 3, M), -1, np.int8)
        folds = np.full((1, 3, MAX_FOLDS), np.nan)
        for k, m in enumerate(MODELS):
            d = data[m]
            st[0, k] = int(Status.parse(d["status"])) if d["status"] != "max_points" else int(Status.NOT_CONVERGED)
            Th[0, k], amp[0, k] = _pad(d["Theta"], M), _pad(d["amplitude3"], M)
            stable[0, k] = _pad(np.asarray(d["stable"], np.int8), M, -1, np.int8)
            folds[0, k] = _pad(sorted(d["folds"]), MAX_FOLDS)
        return TaskResult({"branch_status": st, "branch_Theta": Th, "branch_amplitude3": amp, "branch_stable": stable,
                           "fold_Theta": folds})

    def _accuracy(self, cfg: BifurcationConfig, task: Task) -> TaskResult:
        base = preset("paper-hardening", N=cfg.accuracy_N)
        out = fold_accuracy(base, list(cfg.accuracy_eps), sigma_start=cfg.accuracy_sigma[0],
                            sigma_stop=cfg.accuracy_sigma[1])
        return TaskResult({"accuracy_status": np.array(int(Status.COMPLETED), np.int8),
                           "accuracy_sigma1": out["sigma1"], "accuracy_sigma2": out["sigma2"],
                           "accuracy_sigmaL": out["sigmaL"]})

    def _branch_points(self, cfg: BifurcationConfig, task: Task) -> TaskResult:
        c = regime_preset(cfg, "hardening")
        lo, hi = cfg.Theta_range_hardening
        br = continuation(c, "Theta", lo, hi, ds=1e-2, A0="rest", max_points=cfg.max_points)
        bps = [s for s in br.special_points if str(s.kind) == "bp"][:MAX_BP]
        v: dict[str, np.ndarray] = {
            "bp_status": np.array(int(branch_code(br.status)), np.int8), "bp_Theta": np.full(MAX_BP, np.nan),
            "bp_kind": np.full(MAX_BP, -1, np.int64), "bp_symmetry": np.full(MAX_BP, -1, np.int64)}
        for name in ("bp_parity_phi", "bp_parity_psi", "bp_psi_Fp", "bp_fold_test"):
            v[name] = np.full(MAX_BP, np.nan)
        S = cfg.switch_points
        v.update({"switch_status": np.array(int(Status.PENDING), np.int8), "switch_Theta": np.full(S, np.nan),
                  "switch_amplitude3": np.full(S, np.nan), "switch_asymmetry": np.full(S, np.nan),
                  "switch_n_unstable": np.full(S, -1, np.int64)})
        analyses = []
        for j, s in enumerate(bps):
            an = analyse_branch_point(c, s)
            analyses.append(an)
            v["bp_Theta"][j] = an.param
            v["bp_kind"][j] = BP_KINDS.get(an.kind, -1)
            v["bp_symmetry"][j] = SYMMETRIES.get(an.symmetry, -1)
            v["bp_parity_phi"][j] = np.nan if an.parity_phi is None else an.parity_phi
            v["bp_parity_psi"][j] = np.nan if an.parity_psi is None else an.parity_psi
            v["bp_psi_Fp"][j], v["bp_fold_test"][j] = an.psi_Fp, an.fold_test
        failures: dict[str, str] = {}
        if analyses:
            try:
                sb = switch_branch(c, analyses[0], bounds=cfg.switch_bounds, side=1, ds=1e-3, max_points=S)
            except NUMERICAL_ERRORS as exc:
                v["switch_status"] = np.array(int(Status.FAILED), np.int8)
                failures["switch"] = describe(exc)
            else:
                n = min(S, len(sb.p))
                site = c.disordered_site
                m = mirror_map(c)
                v["switch_status"] = np.array(int(Status.parse(sb.status)), np.int8)
                v["switch_Theta"][:n] = sb.p[:n]
                v["switch_amplitude3"][:n] = 2.0 * np.abs(sb.states[:n, site])
                v["switch_n_unstable"][:n] = sb.n_unstable[:n]
                if m is not None:
                    _, Aa = symmetry_bases(m)
                    y = np.array([split_complex(A) for A in sb.states[:n]])
                    v["switch_asymmetry"][:n] = np.linalg.norm(y @ Aa, axis=1) / np.linalg.norm(y, axis=1)
        return TaskResult(v, failures)

    def _curve(self, cfg: BifurcationConfig, task: Task) -> TaskResult:
        name = cfg.curves[task.region["curve"][0]]
        regime, kind, p2 = name.split(":")
        c = regime_preset(cfg, regime)
        lo, hi = getattr(cfg, f"Theta_range_{regime}")
        br = continuation(c.replace(Theta=lo), "Theta", lo, hi, ds=1e-2, A0="rest", max_points=cfg.max_points)
        points = [s for s in br.special_points if str(s.kind) == kind]
        C = cfg.curve_points
        p1, pp2, amax = np.full((1, 2 * C), np.nan), np.full((1, 2 * C), np.nan), np.full((1, 2 * C), np.nan)
        if not points:
            return TaskResult({"curve_status": np.array([int(Status.FAILED)], np.int8), "curve_p1": p1, "curve_p2": pp2,
                               "curve_max_abs_A": amax}, {name: f"no {kind} point on the {regime} branch in [{lo}, {hi}]"})
        bounds = cfg.hopf_K_bounds if kind == "hopf" else CURVE_BOUNDS[p2]
        f = fold_curve if kind == "fold" else hopf_curve
        halves = [f(c.replace(Theta=lo), points[0], ("Theta", p2), bounds2=bounds, direction=d, ds=1e-2, ds_max=0.1,
                    max_points=C) for d in (-1.0, 1.0)]
        # One curve through the start point: the decreasing half reversed, then the increasing one.
        # (both start at the fold itself: it is kept once)
        a = np.concatenate([halves[0].p1[::-1], halves[1].p1[1:]])
        b = np.concatenate([halves[0].p2[::-1], halves[1].p2[1:]])
        m = np.concatenate([halves[0].max_abs_A[::-1], halves[1].max_abs_A[1:]])
        p1[0], pp2[0], amax[0] = _pad(a, 2 * C), _pad(b, 2 * C), _pad(m, 2 * C)
        worst = max((branch_code(h.status) for h in halves), key=int)
        return TaskResult({"curve_status": np.array([int(worst)], np.int8), "curve_p1": p1, "curve_p2": pp2,
                           "curve_max_abs_A": amax})

    def _coexistence(self, cfg: BifurcationConfig, task: Task) -> TaskResult:
        i = task.region["coexistence_Theta"][0]
        Th = cfg.coexistence_Thetas[i]
        c = regime_preset(cfg, cfg.coexistence_regime)
        # The seed of each Theta is its index: the counts do not depend on how Thetas are split.
        out = coexistence_scan(c, [Th], n_random=cfg.coexistence_random, seed=cfg.seed + i,
                               n_deflation_random=cfg.coexistence_deflation_random, max_attempts=cfg.coexistence_attempts)
        return TaskResult({"coexistence_status": np.array([int(Status.COMPLETED)], np.int8),
                           **{k: np.asarray(out[k], np.int64) for k in ("n_states", "n_stable", "n_stable_localized",
                                                                        "n_time_domain", "time_domain_matched")}})

    # -- derived ----------------------------------------------------------------------------
    def finalize(self, ds: xr.Dataset, cfg: BifurcationConfig) -> xr.Dataset:
        if "fold_accuracy" in cfg.parts:
            e = ds["eps"].values
            for k in ("1", "2"):
                err = np.abs(ds[f"accuracy_sigma{k}"].values - ds["accuracy_sigmaL"].values)
                ds[f"accuracy_err{k}"] = (("eps",), err, {"long_name": f"|sigma_{k} - sigma_L| at the fold"})
                ok = np.isfinite(err) & (err > 0)
                order = float(np.polyfit(np.log(e[ok]), np.log(err[ok]), 1)[0]) if ok.sum() >= 2 else np.nan
                ds[f"accuracy_order{k}"] = ((), order, {"long_name": f"fitted order of the order-{k} fold error in eps"})
        return ds


def branch_code(status: Any) -> Status:
    """A solver's branch status as a stored Status (``max_points``: not converged)."""
    if isinstance(status, str) and status == "max_points":
        return Status.NOT_CONVERGED
    return Status.parse(status)


def fold_rows(ds: xr.Dataset) -> list[dict[str, Any]]:
    """The fold table of a stored bifurcation study: regime, model, fold index, Theta, and the
    signed distance to the nearest fold of the lattice (NaN where the lattice has none)."""
    rows = []
    for regime in ds.regime.values:
        lat = ds["fold_Theta"].sel(regime=regime, model="lattice").values
        lat = lat[np.isfinite(lat)]
        for model in MODELS:
            th = ds["fold_Theta"].sel(regime=regime, model=model).values
            for k in np.flatnonzero(np.isfinite(th)):
                d = th[k] - lat
                near = float(d[np.argmin(np.abs(d))]) if d.size else float("nan")
                rows.append({"regime": str(regime), "model": model, "fold": int(k), "Theta": float(th[k]),
                             "minus_lattice": near})
    return rows


def tables(ds: xr.Dataset) -> dict[str, str]:
    """Markdown tables of a stored bifurcation study (what report.py writes beside it)."""
    quick = (" (quick run: coarse steps and a small chain, not the paper's presets)"
             if str(ds.attrs.get("quick", "")).lower() in ("true", "1") else "")
    out: dict[str, str] = {}
    if "fold_Theta" in ds and np.any(np.isfinite(ds["fold_Theta"].values)):
        lines = [f"Fold positions in Theta (beyond the paper){quick}", "", "| regime | model | fold | Theta | minus nearest lattice fold |",
                 "|---|---|---|---|---|"]
        lines += [f"| {r['regime']} | {r['model']} | {r['fold']} | {r['Theta']:.9f} | {r['minus_lattice']:.2e} |"
                  for r in fold_rows(ds)]
        out["bifurcation-folds.md"] = "\n".join(lines) + "\n"
    if "accuracy_err1" in ds:
        lines = ["Fold of order 1, order 2 and the lattice against eps (N = 5, eps-scaled parameters fixed)", "",
                 "| eps | sigma_1 | sigma_2 | sigma_L | err_1 | err_2 |", "|---|---|---|---|---|---|"]
        for i, e in enumerate(ds.eps.values):
            lines.append(f"| {e:g} | {float(ds.accuracy_sigma1[i]):.9f} | {float(ds.accuracy_sigma2[i]):.9f} | "
                         f"{float(ds.accuracy_sigmaL[i]):.9f} | {float(ds.accuracy_err1[i]):.3e} | "
                         f"{float(ds.accuracy_err2[i]):.3e} |")
        lines.append(f"\nFitted orders in eps: order 1 {float(ds.accuracy_order1):.2f}, order 2 "
                     f"{float(ds.accuracy_order2):.2f}")
        out["bifurcation-fold-accuracy.md"] = "\n".join(lines) + "\n"
    if "bp_Theta" in ds and np.any(np.isfinite(ds["bp_Theta"].values)):
        kinds = {v: k for k, v in BP_KINDS.items()}
        syms = {v: k for k, v in SYMMETRIES.items()}
        lines = ["Branch points of the hardening branch (null vector about the impurity)", "",
                 "| Theta | kind | null vector | parity phi | parity psi | psi.F_p |", "|---|---|---|---|---|---|"]
        for j in np.flatnonzero(np.isfinite(ds["bp_Theta"].values)):
            lines.append(f"| {float(ds.bp_Theta[j]):.9f} | {kinds.get(int(ds.bp_kind[j]), '-')} | "
                         f"{syms.get(int(ds.bp_symmetry[j]), '-')} | {float(ds.bp_parity_phi[j]):+.6f} | "
                         f"{float(ds.bp_parity_psi[j]):+.6f} | {float(ds.bp_psi_Fp[j]):.1e} |")
        out["bifurcation-branch-points.md"] = "\n".join(lines) + "\n"
    if "n_states" in ds:
        lines = ["Coexisting steady states against Theta", "",
                 "| Theta | states | stable | stable localized | time-domain end states | found by Newton |",
                 "|---|---|---|---|---|---|"]
        for i, th in enumerate(ds.coexistence_Theta.values):
            lines.append(f"| {th:g} | {int(ds.n_states[i])} | {int(ds.n_stable[i])} | {int(ds.n_stable_localized[i])} | "
                         f"{int(ds.n_time_domain[i])} | {int(ds.time_domain_matched[i])} |")
        out["bifurcation-coexistence.md"] = "\n".join(lines) + "\n"
    return out
