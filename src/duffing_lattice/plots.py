"""Figures of the paper, drawn from stored Datasets only (never from in-memory results).

Colour convention of the paper: viridis for hardening, plasma for softening (:data:`CMAPS`, the
one table of it). Every figure is written as PNG and PDF through ``duffing_lattice.atomic``.

Figures are ``matplotlib.figure.Figure`` objects made without pyplot: they belong to no GUI
backend and need no display, so importing this module selects no backend and changes no global
matplotlib state. ``savefig`` renders with the file format's own canvas (Agg for PNG).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, TypeVar

import numpy as np
import numpy.typing as npt
import xarray as xr
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.colors import Colormap
from matplotlib.figure import Figure

from .atomic import atomic_output
from .errors import StoreError
from .params import close_match
from .status import Status

#: The paper's colour maps: viridis for hardening, plasma for softening.
CMAPS = {"hardening": "viridis", "softening": "plasma"}

FigureFn = Callable[[xr.Dataset, Path], list[Path]]
F = TypeVar("F", bound=FigureFn)


_SIGN_REGIME = {1: "hardening", -1: "softening"}


def cmap(regime: Any) -> Colormap:
    """The colour map of a regime ("hardening", "softening", or the sign +1 / -1); viridis otherwise."""
    if isinstance(regime, (int, np.integer)) and not isinstance(regime, bool):
        regime = _SIGN_REGIME.get(int(regime), "")
    return colormaps[CMAPS.get(str(regime), "viridis")]


def colour(regime: Any, x: float = 0.35) -> tuple[float, float, float, float]:
    return cmap(regime)(x)


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    """A pyplot-free ``Figure`` and its axes (``Figure.subplots`` keywords: squeeze, sharex, gridspec_kw)."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


def save(fig: Figure, out: Path, stem: str) -> list[Path]:
    """PNG (150 dpi) and PDF, each written atomically (``duffing_lattice.atomic``)."""
    paths = []
    for ext in ("png", "pdf"):
        final = Path(out) / f"{stem}.{ext}"
        with atomic_output(final, suffix=f".{ext}") as tmp:
            fig.savefig(tmp, dpi=150, bbox_inches="tight", format=ext)
        paths.append(final)
    return paths


FIGURES: dict[str, FigureFn] = {}


def figure(name: str) -> Callable[[F], F]:
    """Register the figures of the study ``name`` (the decorator fills :data:`FIGURES`)."""
    def deco(fn: F) -> F:
        FIGURES[name] = fn
        return fn
    return deco


def figures(ds: xr.Dataset, out: Path) -> list[Path]:
    """All figures of a stored study Dataset (dispatch on its ``study`` attribute).

    Raises ``StoreError`` when the Dataset names no study or one without figures.
    """
    name = str(ds.attrs.get("study", ""))
    fn = FIGURES.get(name)
    if fn is None:
        raise StoreError(f"no figures for study {name!r}: the Dataset's 'study' attribute must be one of "
                         f"{sorted(FIGURES)}" + close_match(name, FIGURES))
    return fn(ds, Path(out))


def _status_label(code: Any) -> str:
    try:
        return Status.parse(int(code)).label
    except ValueError:
        return f"status {code}"


# --- robustness --------------------------------------------------------------------------------
@figure("robustness")
def robustness(ds: xr.Dataset, out: Path) -> list[Path]:
    paths = []
    site = ds.site.values
    for terms in ds.terms.values:
        for regime in ds.regime.values:
            sub = ds.sel(terms=terms, regime=regime)
            nd = sub.sizes["delta"]
            fig, axes = subplots(2, nd, figsize=(3.2 * nd, 5.6), sharex=True, squeeze=False)
            cm = cmap(regime)
            for j, d in enumerate(sub.delta.values):
                s = sub.sel(delta=d)
                rate = float(s.acceptance_rate.sel(rule="literal"))
                for i, (name, ref, lab) in enumerate((("u", s.reference_u_amplitude, "u amplitude"),
                                                      ("a", 2 * s.reference_A_abs, "a = 2|A|"))):
                    ax = axes[i, j]
                    m, sd = s[f"mean_{name}"].values, s[f"sd_{name}"].values
                    ax.fill_between(site, m - sd, m + sd, color=cm(0.55), alpha=0.35, lw=0, label="mean ± SD")
                    ax.plot(site, m, color=cm(0.55), lw=1.5, label="mean (accepted)")
                    ax.plot(site, ref.values, color=cm(0.05), lw=1.2, ls="--", label="reference")
                    r = s[f"rsd_{name}"].values
                    if np.any(np.isfinite(r)):
                        ax.text(0.02, 0.97, f"RSD min {np.nanmin(r):.3f}\nmax {np.nanmax(r):.3f}\nmean {np.nanmean(r):.3f}",
                                transform=ax.transAxes, va="top", fontsize=7)
                    if j == 0:
                        ax.set_ylabel(f"{lab} (dimensionless)")
                    if i == 0:
                        ax.set_title(f"δ = {100 * d:g} %, accepted {100 * rate:.1f} %", fontsize=9)
                    if i == 1:
                        ax.set_xlabel("site n")
            axes[0, 0].legend(fontsize=7, loc="upper right")
            fig.suptitle(f"{regime}, terms = {terms}: {int(ds.sizes['sample'])} samples per δ", fontsize=10)
            paths += save(fig, out, f"robustness-{regime}-{terms}")
    return paths


def _gray_nonconverged(ax: Axes, x: npt.ArrayLike, status: npt.ArrayLike, label: bool = True) -> None:
    """Shade the points that did not meet the steady-state criterion (the paper's gray region)."""
    bad = np.asarray(status) != int(Status.CONVERGED)
    if not np.any(bad):
        return
    x = np.asarray(x, dtype=float)
    dx = float(np.diff(x).mean()) / 2 if x.size > 1 else 0.5
    first = True
    for xi in np.asarray(x)[bad]:
        ax.axvspan(xi - dx, xi + dx, color="0.8", alpha=0.6, lw=0,
                   label="no steady state" if (label and first) else None)
        first = False


# --- disorder sweep ------------------------------------------------------------------------------
@figure("disorder-sweep")
def disorder_sweep(ds: xr.Dataset, out: Path) -> list[Path]:
    paths = []
    for pol in ds.polarity.values:
        fig, axes = subplots(2, ds.sizes["regime"] * 2, figsize=(4.2 * ds.sizes["regime"] * 2, 6.4), squeeze=False)
        for ir, reg in enumerate(ds.regime.values):
            cm = cmap(reg)
            for jp, (panel, _xname, xlabel) in enumerate((("disorder", "disorder", "f(20) / ω0²"),
                                                          ("Theta", "Theta", "Θ = Ω / ω0"))):
                col = 2 * ir + jp
                sub = ds.sel(regime=reg, polarity=pol)
                x = (sub.disorder.values if panel == "disorder" else sub.Theta.values)
                up = sub.sel(direction="up")
                u = up[f"{panel}_sweep_u_amplitude"].values
                ax = axes[0, col]
                im = ax.pcolormesh(x, ds.site.values, u.T, cmap=cm, shading="nearest")
                fig.colorbar(im, ax=ax, label="u amplitude")
                ax.set_xlabel(xlabel)
                ax.set_ylabel("site n")
                ax.set_title(f"{reg}: {panel} sweep (up)", fontsize=9)
                ax2 = axes[1, col]
                site = int(ds.sizes["site"] // 2)
                for d, ls in (("up", "-"), ("down", "--")):
                    s = sub.sel(direction=d)
                    ax2.plot(x, s[f"{panel}_sweep_u_amplitude"].values[:, site], ls, color=cm(0.3 if d == "up" else 0.7),
                             marker="o", ms=3, label=f"sweep {d}")
                _gray_nonconverged(ax2, x, up[f"{panel}_sweep_status"].values)
                ax2.set_xlabel(xlabel)
                ax2.set_ylabel(f"u amplitude, site {site}")
                ax2.legend(fontsize=7)
        fig.suptitle(f"Soliton nucleation, {pol} disorder, numerical continuation", fontsize=10)
        fig.tight_layout()
        paths += save(fig, out, f"disorder-sweep-{pol}")
    return paths


# --- time evolution ------------------------------------------------------------------------------
@figure("time-evolution")
def time_evolution(ds: xr.Dataset, out: Path) -> list[Path]:
    nT = ds.sizes["Theta"]
    fig, axes = subplots(nT, 2, figsize=(10, 3.0 * nT), squeeze=False, gridspec_kw={"width_ratios": [3, 1]})
    cm = cmap(json_regime(ds))
    for i, Th in enumerate(ds.Theta.values):
        s = ds.sel(Theta=Th)
        ax = axes[i, 0]
        im = ax.pcolormesh(ds.time.values, ds.site.values, s.A_abs.values.T, cmap=cm, shading="nearest")
        fig.colorbar(im, ax=ax, label="|A_n(t)|")
        label = _status_label(s.status)
        ax.set_title(f"Θ = {Th:g}: {label}", fontsize=9)
        ax.set_ylabel("site n")
        ax.set_xlabel("t (dimensionless)")
        ax2 = axes[i, 1]
        ax2.fill_between(ds.site.values, s.late_min.values, s.late_max.values, color=cm(0.6), alpha=0.4,
                         label="late window min-max")
        ax2.plot(ds.site.values, s.final_A_abs.values, color=cm(0.1), label="t = t_max")
        ax2.set_xlabel("site n")
        ax2.set_ylabel("|A_n|")
        ax2.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, out, "time-evolution")


def json_regime(ds: xr.Dataset) -> str:
    try:
        return str(json.loads(ds.attrs.get("config", "{}")).get("regime", "softening"))
    except ValueError:
        return "softening"


# --- saturation ------------------------------------------------------------------------------------
@figure("saturation")
def saturation(ds: xr.Dataset, out: Path) -> list[Path]:
    paths = []
    for reg in ds.regime.values:
        nC = ds.sizes["C_l1"]
        fig, axes = subplots(1, nC, figsize=(4.4 * nC, 3.8), squeeze=False)
        s = ds.sel(regime=reg)
        Th = s.Theta.values
        for j, C in enumerate(ds.C_l1.values):
            ax = axes[0, j]
            z = s.log10_E_c.sel(C_l1=C).values
            z = np.where(s.status.sel(C_l1=C).values == int(Status.CONVERGED), z, np.nan)  # non-converged left blank
            im = ax.pcolormesh(Th, ds.N.values, z, cmap=cmap(reg), shading="nearest")
            fig.colorbar(im, ax=ax, label="log10 E_c (disordered site)")
            ax.set_xlabel("Θ = Ω / ω0")
            ax.set_ylabel("N")
            ax.set_title(f"C_l(1) = {100 * C:g} % ω0²; blank: no steady state", fontsize=9)
        fig.suptitle(f"Saturation in N, {reg}", fontsize=10)
        fig.tight_layout()
        paths += save(fig, out, f"saturation-{reg}")
    return paths


# --- one-dof -------------------------------------------------------------------------------------
@figure("one-dof")
def one_dof(ds: xr.Dataset, out: Path) -> list[Path]:
    nr = ds.sizes["regime"]
    fig, axes = subplots(nr, 3, figsize=(13, 3.6 * nr), squeeze=False)
    for i, reg in enumerate(ds.regime.values):
        s = ds.sel(regime=reg)
        cm = cmap(reg)
        Th = ds.Theta.values
        for j, (var, lab) in enumerate((("u_amplitude", "u amplitude"), ("a", "a"), ("gamma", "γ (rad)"))):
            ax = axes[i, j]
            for r in ds.root.values:
                y = s[var].sel(root=r).values
                st = s.stable.sel(root=r).values
                ax.plot(Th, np.where(st == 1, y, np.nan), "-", color=cm(0.25 + 0.15 * r), lw=1.6,
                        label="stable" if r == 0 else None)
                ax.plot(Th, np.where(st == 0, y, np.nan), ":", color=cm(0.25 + 0.15 * r), lw=1.2,
                        label="unstable" if r == 0 else None)
            if var == "u_amplitude":
                ax.plot(s.validation_Theta.values, s.validation_u_numeric.values, "ks", ms=4, mfc="none",
                        label="full equation")
            ax.set_xlabel("Θ = Ω / ω0")
            ax.set_ylabel(lab)
            ax.set_title(f"{reg}", fontsize=9)
            if j == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    return save(fig, out, "one-dof")


# --- validation ----------------------------------------------------------------------------------
@figure("validation")
def validation(ds: xr.Dataset, out: Path) -> list[Path]:
    paths = []
    site = ds.site.values
    for reg in ds.regime.values:
        nF = ds.sizes["F"]
        fig, axes = subplots(1, nF, figsize=(4.2 * nF, 3.6), squeeze=False)
        cm = cmap(reg)
        for j, F in enumerate(ds.F.values):
            s = ds.sel(regime=reg, F=F)
            ax = axes[0, j]
            ax.plot(site, s.lattice_u.values, "ks", ms=3.5, mfc="none", label="lattice (from rest)")
            ax.plot(site, s.order1_u.values, "-", color=cm(0.25), label=f"order 1, RMSE {float(s.rmse_eps):.4f}")
            ax.plot(site, s.order2_u.values, "--", color=cm(0.7), label=f"order 2, RMSE {float(s.rmse_eps2):.4f}")
            ax.set_title(f"{reg}, F = {F:g} m/s²", fontsize=9)
            ax.set_xlabel("site n")
            ax.set_ylabel("u amplitude (dimensionless)")
            ax.legend(fontsize=7)
        fig.tight_layout()
        paths += save(fig, out, f"validation-{reg}")
    # Appendix: the order-2 solution continued in Theta, lattice points from rest.
    fig, ax = subplots(figsize=(6.5, 4))
    z = ds.surface_order2_u.values
    im = ax.pcolormesh(ds.surface_Theta.values, site, z.T, cmap="viridis", shading="nearest")
    fig.colorbar(im, ax=ax, label="u amplitude (order 2, continuation)")
    lat = ds.surface_lattice_u.values
    for i, th in enumerate(ds.surface_Theta.values):
        if np.all(np.isfinite(lat[i])):
            err = np.max(np.abs(lat[i] - z[i]))
            ax.plot([th], [site[np.argmax(lat[i])]], "ks", ms=5, mfc="none")
            ax.annotate(f"{err:.3f}", (th, site[np.argmax(lat[i])]), fontsize=6, xytext=(2, 4), textcoords="offset points")
    ax.set_xlabel("Θ = Ω / ω0")
    ax.set_ylabel("site n")
    ax.set_title("order 2 (surface) vs lattice (squares: peak site, max |difference|)", fontsize=9)
    fig.tight_layout()
    return paths + save(fig, out, "validation-surface")


# --- disorder toggle -----------------------------------------------------------------------------
@figure("disorder-toggle")
def disorder_toggle(ds: xr.Dataset, out: Path) -> list[Path]:
    cfg = json.loads(ds.attrs.get("config", "{}"))
    nr = ds.sizes["regime"]
    fig, axes = subplots(2, nr, figsize=(6 * nr, 6.5), squeeze=False, gridspec_kw={"height_ratios": [2, 1]})
    for j, reg in enumerate(ds.regime.values):
        s = ds.sel(regime=reg)
        ax = axes[0, j]
        im = ax.pcolormesh(ds.period.values, ds.site.values, s.envelope.values.T, cmap=cmap(reg), shading="nearest")
        fig.colorbar(im, ax=ax, label="max |u_n| per period")
        for key in ("on_period", "off_period"):
            if key in cfg:
                ax.axvline(cfg[key], color="w", ls="--", lw=1)
        ax.set_title(f"{reg}: disorder on at period {cfg.get('on_period')}, off at {cfg.get('off_period')}", fontsize=9)
        ax.set_ylabel("site n")
        ax2 = axes[1, j]
        T = 2 * np.pi / float(cfg.get(f"Theta_{reg}", 1 / 3))
        ax2.plot(s.t_probe.values / T, s.u_probe.values, color=colour(reg, 0.3), lw=0.3)
        ax2.set_xlabel("forcing periods")
        ax2.set_ylabel("u of the perturbed oscillator")
    fig.tight_layout()
    return save(fig, out, "disorder-toggle")


# --- nonlinear coupling --------------------------------------------------------------------------
@figure("nonlinear-coupling")
def nonlinear_coupling(ds: xr.Dataset, out: Path) -> list[Path]:
    paths = []
    for reg in ds.regime.values:
        s = ds.sel(regime=reg)
        nC = ds.sizes["C_nl1"]
        fig, axes = subplots(1, nC + 1, figsize=(4 * (nC + 1), 3.6), squeeze=False)
        Th = s.Theta.values
        for j, C in enumerate(ds.C_nl1.values):
            ax = axes[0, j]
            z = np.where(s.status.sel(C_nl1=C).values[:, None] == int(Status.CONVERGED), s.u_amplitude.sel(C_nl1=C).values, np.nan)
            im = ax.pcolormesh(Th, ds.site.values, z.T, cmap=cmap(reg), shading="nearest")
            fig.colorbar(im, ax=ax, label="u amplitude")
            ax.set_title(f"C_nl(1) = {C:g} β", fontsize=9)
            ax.set_xlabel("Θ")
            ax.set_ylabel("site n")
        ax = axes[0, -1]
        centre = ds.sizes["site"] // 2
        for j, C in enumerate(ds.C_nl1.values):
            ax.plot(Th, s.u_amplitude.sel(C_nl1=C).values[:, centre], "o-", ms=3, color=cmap(reg)(0.15 + 0.7 * j / max(nC - 1, 1)),
                    label=f"C_nl(1) = {C:g} β")
        ax.set_xlabel("Θ")
        ax.set_ylabel(f"u amplitude, site {centre}")
        ax.legend(fontsize=7)
        fig.suptitle(f"Nonlinear coupling, {reg}", fontsize=10)
        fig.tight_layout()
        paths += save(fig, out, f"nonlinear-coupling-{reg}")
    return paths


# --- continuation --------------------------------------------------------------------------------
@figure("continuation")
def continuation(ds: xr.Dataset, out: Path) -> list[Path]:
    """Branches coloured by stability; special points marked; the time-domain disorder sweep of
    the same folder overlaid when its store exists."""
    sweep = None
    p = Path(out) / "disorder-sweep.zarr"
    if p.exists():
        from .store import open_zarr
        sweep = open_zarr(p)
    cases = [str(c) for c in ds.case.values]
    groups: dict[str, list[str]] = {}
    for c in cases:
        key = "one-dof" if c.startswith("one-dof") else c.split("-")[1]
        groups.setdefault(key, []).append(c)
    fig, axes = subplots(1, len(groups), figsize=(5.5 * len(groups), 4), squeeze=False)
    marks = {0: ("o", "fold"), 1: ("*", "Hopf"), 2: ("d", "branch point")}
    for ax, (key, cs) in zip(axes[0], groups.items(), strict=True):
        cm = cmap("softening" if key == "softening" else "hardening")
        for k, c in enumerate(cs):
            s = ds.sel(case=c)
            th, a, nu = s.Theta.values, s.u_amplitude.values, s.n_unstable.values
            ax.plot(th, np.where(nu == 0, a, np.nan), "-", color=cm(0.2 + 0.5 * k), lw=1.6, label=f"{c} stable")
            ax.plot(th, np.where(nu > 0, a, np.nan), ":", color=cm(0.2 + 0.5 * k), lw=1.2, label=f"{c} unstable")
            for j in range(ds.sizes["special"]):
                kind = int(s.special_kind.values[j])
                if kind < 0:
                    continue
                x = s.special_Theta.values[j]
                ok = np.isfinite(th)
                order = np.lexsort((a[ok], th[ok]))   # by Theta, ties by amplitude
                y = np.interp(x, th[ok][order], a[ok][order]) if np.any(ok) else np.nan
                ax.plot([x], [y], marks[kind][0], color="k", ms=6, mfc="none")
        if sweep is not None and key in [str(r) for r in sweep.regime.values] and "negative" in [str(x) for x in sweep.polarity.values]:
            sw = sweep.sel(regime=key, polarity="negative")
            site = sw.sizes["site"] // 2
            for d, mk in (("up", "^"), ("down", "v")):
                ax.plot(sw.Theta.values, sw.Theta_sweep_u_amplitude.sel(direction=d).values[:, site], mk, color="0.3",
                        ms=4, mfc="none", label=f"time domain, sweep {d}")
        for m, lab in marks.values():
            ax.plot([], [], m, color="k", mfc="none", label=lab)
        ax.set_xlabel("Θ = Ω / ω0")
        ax.set_ylabel("u amplitude at the disordered site")
        ax.set_title(key, fontsize=9)
        ax.legend(fontsize=6)
    fig.tight_layout()
    return save(fig, out, "continuation")


# --- bifurcation (issue 15; beyond the paper) ---------------------------------------------------
_BEYOND = "Beyond the paper"
_MODEL_STYLE = {"order1": ("order 1", 0.25), "order2": ("order 2", 0.65), "lattice": ("lattice", None)}


def _model_colour(model: str, regime: str) -> Any:
    x = _MODEL_STYLE[model][1]
    return "k" if x is None else cmap(regime)(x)


@figure("bifurcation")
def bifurcation(ds: xr.Dataset, out: Path) -> list[Path]:
    """Overlay of the lattice, order-1 and order-2 branches (3 Theta amplitude at the impurity,
    unstable dashed, folds marked), the two-parameter fold / Hopf curves in (Theta, parameter),
    and the count of coexisting states against Theta. None of these is a figure of the paper."""
    paths: list[Path] = []
    quick = str(ds.attrs.get("quick", "")).lower() in ("true", "1")
    tag = " (quick run)" if quick else ""
    if "branch_Theta" in ds and np.any(np.isfinite(ds.branch_Theta.values)):
        regimes = [str(r) for r in ds.regime.values]
        fig, axes = subplots(1, len(regimes), figsize=(6.0 * len(regimes), 4.2), squeeze=False)
        for ax, regime in zip(axes[0], regimes, strict=True):
            for model in ("order1", "order2", "lattice"):
                s = ds.sel(regime=regime, model=model)
                th, a, st = s.branch_Theta.values, s.branch_amplitude3.values, s.branch_stable.values
                col = _model_colour(model, regime)
                lw = 1.8 if model == "lattice" else 1.3
                ax.plot(th, np.where(st == 1, a, np.nan), "-", color=col, lw=lw, label=f"{_MODEL_STYLE[model][0]} stable")
                ax.plot(th, np.where(st == 0, a, np.nan), "--", color=col, lw=0.9, label=f"{_MODEL_STYLE[model][0]} unstable")
                ok = np.isfinite(th) & np.isfinite(a)
                for f in s.fold_Theta.values[np.isfinite(s.fold_Theta.values)]:
                    if np.any(ok):
                        # the fold's amplitude: the branch point nearest in Theta
                        j = int(np.argmin(np.abs(th[ok] - f)))
                        ax.plot([f], [a[ok][j]], "o", color=col, ms=5, mfc="none")
            if "switch_Theta" in ds and regime == "hardening" and np.any(np.isfinite(ds.switch_Theta.values)):
                ax.plot(ds.switch_Theta.values, ds.switch_amplitude3.values, "-.", color="0.5", lw=1.0,
                        label="switched (asymmetric) branch, order 2")
            ax.plot([], [], "o", color="k", mfc="none", label="fold")
            ax.set_xlabel("Θ = Ω / ω0")
            ax.set_ylabel("|u at 3Θ| at the impurity")
            ax.set_title(f"{regime}{tag}", fontsize=9)
            ax.legend(fontsize=6)
        fig.suptitle(f"{_BEYOND}: branches of the lattice and of the amplitude equations", fontsize=10)
        fig.tight_layout()
        paths += save(fig, out, "bifurcation-overlay")
    if "curve_p1" in ds and np.any(np.isfinite(ds.curve_p1.values)):
        curves = [str(c) for c in ds.curve.values]
        fig, axes = subplots(1, len(curves), figsize=(4.2 * len(curves), 3.8), squeeze=False)
        for ax, name in zip(axes[0], curves, strict=True):
            regime, kind, p2 = name.split(":")
            s = ds.sel(curve=name)
            ax.plot(s.curve_p1.values, s.curve_p2.values, "-", color=cmap(regime)(0.3), lw=1.6)
            ax.set_xlabel("Θ = Ω / ω0")
            ax.set_ylabel({"mu": "μ at the impurity", "K": "K (forcing)", "chi_l": "χ_l (linear coupling)"}.get(p2, p2))
            ax.set_title(f"{regime}: {kind} curve (Θ, {p2}){tag}", fontsize=9)
        fig.suptitle(f"{_BEYOND}: two-parameter fold and Hopf curves (the localized branch exists / is bistable "
                     "on one side)", fontsize=10)
        fig.tight_layout()
        paths += save(fig, out, "bifurcation-fold-curves")
    if "n_states" in ds and np.all(ds.n_states.values >= 0):
        fig, ax = subplots(figsize=(6.0, 3.8))
        th = ds.coexistence_Theta.values
        for k, (var, lab) in enumerate((("n_states", "steady states"), ("n_stable", "stable"),
                                        ("n_stable_localized", "stable localized"),
                                        ("n_time_domain", "end states from random starts"))):
            ax.plot(th, ds[var].values, "o-", color=cmap("softening")(0.15 + 0.22 * k), ms=4, label=lab)
        ax.set_xlabel("Θ = Ω / ω0")
        ax.set_ylabel("count")
        ax.legend(fontsize=7)
        fig.suptitle(f"{_BEYOND}: coexisting steady states against Θ{tag}", fontsize=10)
        fig.tight_layout()
        paths += save(fig, out, "bifurcation-coexistence")
    return paths
