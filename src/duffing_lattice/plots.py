"""Figures of the paper, drawn from stored Datasets only (never from in-memory results).

Each figure is the paper's figure it reproduces: :data:`PAPER_FIGURES` (the one table of them,
numbered in order of appearance in paper.tex) gives its LaTeX label, number and what it shows;
the panels carry the paper's letters (a), (b), ... and mathematical labels. Figures are drawn at
print size (7.0 in for the paper's two-column ``figure*``, 3.4 in for a single column) with
fonts >= 7 pt. Colour convention of the paper: viridis for hardening, plasma for softening
(:data:`CMAPS`). Runs that did not meet the steady-state criterion are never drawn as results:
heat-map cells are grey ("no steady state", in the legend) and RMSE values are withheld. A quick
run (dataset attribute ``quick``) is stamped in a corner of every figure. Every figure is written
as PNG and PDF through ``duffing_lattice.atomic``.

Figures are ``matplotlib.figure.Figure`` objects made without pyplot: they belong to no GUI
backend and need no display, so importing this module selects no backend and changes no global
matplotlib state (the style is applied with ``rc_context`` while a figure is drawn, then
restored). ``savefig`` renders with the file format's own canvas (Agg for PNG).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any, Callable, Mapping, NamedTuple, TypeVar

import numpy as np
import numpy.typing as npt
import xarray as xr
from matplotlib import colormaps, rc_context
from matplotlib.axes import Axes
from matplotlib.colors import Colormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import ScaledTranslation

from .atomic import atomic_output
from .errors import StoreError
from .params import close_match
from .status import Status

#: The paper's colour maps: viridis for hardening, plasma for softening.
CMAPS = {"hardening": "viridis", "softening": "plasma"}

#: Print widths (inches): one column, and the paper's two-column ``figure*``.
COLUMN_IN = 3.4
PAGE_IN = 7.0

#: The style figures are drawn with (fonts >= 7 pt at print size).
STYLE: Mapping[str, Any] = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "xtick.labelsize": 7, "ytick.labelsize": 7,
    "legend.fontsize": 7, "figure.titlesize": 8, "lines.linewidth": 1.1, "lines.markersize": 3.5,
    "axes.linewidth": 0.6, "legend.frameon": False, "pcolor.shading": "nearest",
}

#: Colour of cells and bands that did not meet the steady-state criterion (the paper's grey).
NO_STEADY = "0.78"

THETA = r"$\Theta = \Omega/\omega_0$"
SITE = r"site $n$"


class PaperFigure(NamedTuple):
    """A figure (or table) of the paper: its LaTeX label, its number, what it shows."""

    label: str
    number: str
    summary: str


#: study figure stem -> the paper's figure it reproduces. Numbers follow the order of appearance
#: in paper.tex (Fig. 1 "Sistema" is the model sketch; it has no study). Stems not listed here
#: (the continuation figure, the robustness diagnostics) go beyond the paper.
PAPER_FIGURES: dict[str, PaperFigure] = {
    "validation-hardening": PaperFigure("ValidationHardening", "Fig. 2",
                                        "order 1 and order 2 against the lattice from rest, hardening, panels (a)-(c): F"),
    "validation-softening": PaperFigure("ValidationSoftening", "Fig. 3",
                                        "order 1 and order 2 against the lattice from rest, softening, panels (a)-(c): F"),
    "one-dof": PaperFigure("1DOF", "Fig. 4",
                           "1-DOF superharmonic response: (a)-(c) hardening, (d)-(f) softening; u, a, gamma"),
    "disorder-sweep-negative": PaperFigure("Prova_de_soliton", "Fig. 5",
                                           "soliton nucleation sweeps, negative disorder: (a, c) disorder, (b, d) Theta"),
    "disorder-toggle": PaperFigure("TimeResponse", "Fig. 6",
                                   "disorder toggled on and off: (a) hardening, (b) softening"),
    "saturation-hardening": PaperFigure("HardeningFig5", "Fig. 7",
                                        "saturation in the number of oscillators N, hardening: log10 E_c over (Theta, N)"),
    "saturation-softening": PaperFigure("SofteningFig5", "Fig. 8",
                                        "saturation in the number of oscillators N, softening: log10 E_c over (Theta, N)"),
    "robustness-hardening-derived": PaperFigure("PerturbedHardening", "Fig. 9",
                                                "Monte Carlo profiles under uncertainty, hardening (derived terms)"),
    "robustness-hardening-paper": PaperFigure("PerturbedHardening", "Fig. 9",
                                              "Monte Carlo profiles under uncertainty, hardening (the paper's terms)"),
    "robustness-softening-derived": PaperFigure("PerturbedSoftening", "Fig. 10",
                                                "Monte Carlo profiles under uncertainty, softening (derived terms)"),
    "robustness-softening-paper": PaperFigure("PerturbedSoftening", "Fig. 10",
                                              "Monte Carlo profiles under uncertainty, softening (the paper's terms)"),
    "robustness-acceptance": PaperFigure("tab:acceptance_rates", "Table 1",
                                         "acceptance rate against delta with 95 % Clopper-Pearson bars"),
    "validation-surface": PaperFigure("validação_soliton_num", "Fig. 11",
                                      "order-2 surface over (Theta, n) with lattice points from rest, hardening"),
    "disorder-sweep-positive": PaperFigure("prova_de_solitonIMPpos", "Fig. 12",
                                           "soliton nucleation sweeps, positive disorder: (a, c) disorder, (b, d) Theta"),
    "nonlinear-coupling-hardening": PaperFigure("ParamKnlNH", "Fig. 13", "nonlinear coupling C_nl, hardening"),
    "nonlinear-coupling-softening": PaperFigure("ParamKnlNS", "Fig. 14", "nonlinear coupling C_nl, softening"),
    "time-evolution": PaperFigure("Timeevo", "Fig. 15",
                                  "space-time |A_n(t)|: (a, b) converged, (c, d) periodic, (e, f) irregular"),
}


def paper_figure(stem: str) -> PaperFigure | None:
    """The paper's figure a study figure (file stem, with or without extension) reproduces."""
    return PAPER_FIGURES.get(Path(str(stem)).stem if str(stem).endswith((".png", ".pdf")) else str(stem))


FigureFn = Callable[[xr.Dataset, Path], list[Path]]
F = TypeVar("F", bound=FigureFn)


_SIGN_REGIME = {1: "hardening", -1: "softening"}


def cmap(regime: Any) -> Colormap:
    """The colour map of a regime ("hardening", "softening", or the sign +1 / -1); viridis otherwise."""
    if isinstance(regime, (int, np.integer)) and not isinstance(regime, bool):
        regime = _SIGN_REGIME.get(int(regime), "")
    return colormaps[CMAPS.get(str(regime), "viridis")]


def masked_cmap(regime: Any) -> Colormap:
    """The regime's colour map with NaN cells drawn grey (no steady state)."""
    return cmap(regime).with_extremes(bad=NO_STEADY)


def colour(regime: Any, x: float = 0.35) -> tuple[float, float, float, float]:
    return cmap(regime)(x)


def subplots(nrows: int = 1, ncols: int = 1, *, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    """A pyplot-free ``Figure`` (constrained layout) and its axes (``Figure.subplots`` keywords)."""
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kw)


def is_quick(attrs: Mapping[str, Any]) -> bool:
    """Whether a stored Dataset (its attributes) comes from a ``--quick`` run.

    Read defensively: the runner stores ``quick`` as 1 / 0 (older stores: True / False, or
    the strings "true" / "1").
    """
    q = attrs.get("quick", False)
    if isinstance(q, str):
        return q.strip().lower() in ("1", "true", "yes")
    try:
        return bool(int(q))
    except (TypeError, ValueError):
        return False


def quick_text(ds: xr.Dataset) -> str:
    """The stamp of a quick run: what is coarse about it."""
    n = f", {int(ds.sizes['sample'])} samples per cell" if "sample" in ds.sizes else ""
    return f"QUICK RUN: coarse{n}, not a result"


def letter(ax: Axes, text: str) -> None:
    """The paper's panel letter: "(a)" in front of the axes' title, which moves to the left."""
    title = ax.get_title()
    ax.set_title("")
    ax.set_title(f"({text}) {title}".rstrip(), loc="left")


def corner(ax: Axes, text: str, loc: str = "upper left") -> None:
    """A short label inside the axes, on a white box (for heat maps)."""
    x, ha = (0.03, "left") if "left" in loc else (0.97, "right")
    y, va = (0.96, "top") if "upper" in loc else (0.04, "bottom")
    ax.text(x, y, text, transform=ax.transAxes, ha=ha, va=va, fontsize=7,
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})


LETTERS = "abcdefghijklmnopqrstuvwxyz"


def save(fig: Figure, out: Path, stem: str, ds: xr.Dataset | None = None) -> list[Path]:
    """PNG (200 dpi) and PDF, each written atomically (``duffing_lattice.atomic``).

    With ``ds``: the paper's figure number and label (:data:`PAPER_FIGURES`) at the top left and,
    for a quick run, the stamp :func:`quick_text` in red at the top right.
    """
    pf = paper_figure(stem)
    if ds is not None:
        head = f"{pf.number} \u201c{pf.label}\u201d" if pf else "beyond the paper"
        fig.text(0.0, 1.0, head, ha="left", va="bottom", fontsize=7, color="0.3", transform=fig.transFigure)
        if is_quick(ds.attrs):
            # One line above the figure label (a narrow figure has no room beside it).
            above = fig.transFigure + ScaledTranslation(0, 10 / 72, fig.dpi_scale_trans)
            fig.text(0.0, 1.0, quick_text(ds), ha="left", va="bottom", fontsize=7, color="#c00000",
                     fontweight="bold", transform=above)
    paths = []
    for ext in ("png", "pdf"):
        final = Path(out) / f"{stem}.{ext}"
        with atomic_output(final, suffix=f".{ext}") as tmp:
            fig.savefig(tmp, dpi=200, bbox_inches="tight", pad_inches=0.04, format=ext)
        paths.append(final)
    return paths


FIGURES: dict[str, FigureFn] = {}


def figure(name: str) -> Callable[[F], F]:
    """Register the figures of the study ``name`` (the decorator fills :data:`FIGURES`); the
    function runs inside the figure style :data:`STYLE`."""
    def deco(fn: F) -> F:
        @functools.wraps(fn)
        def styled(ds: xr.Dataset, out: Path) -> list[Path]:
            with rc_context(dict(STYLE)):  # type: ignore[arg-type]  # keys checked by matplotlib at run time
                return fn(ds, out)
        FIGURES[name] = styled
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


def _config(ds: xr.Dataset) -> dict[str, Any]:
    try:
        cfg = json.loads(ds.attrs.get("config", "{}"))
    except ValueError:
        return {}
    return cfg if isinstance(cfg, dict) else {}


def _case(ds: xr.Dataset) -> dict[str, Any]:
    from .cases import CASE_DEFAULTS
    return {**CASE_DEFAULTS, **_config(ds).get("case", {})}


def _disordered_site(ds: xr.Dataset, N: int) -> int:
    site = _case(ds).get("disorder_site")
    return int(site) if site is not None else N // 2


def _converged(status: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    return np.asarray(np.asarray(status) == int(Status.CONVERGED), dtype=bool)


def no_steady_handle() -> Patch:
    return Patch(facecolor=NO_STEADY, edgecolor="0.5", lw=0.5, label="no steady state")


def _heatmap(fig: Figure, ax: Axes, x: npt.ArrayLike, y: npt.ArrayLike, z: npt.ArrayLike, ok: npt.ArrayLike,
             regime: Any, label: str, **kw: Any) -> None:
    """A heat map whose non-steady cells (``ok`` False, broadcast over z) are grey."""
    z = np.where(np.broadcast_to(np.asarray(ok, bool), np.shape(z)), z, np.nan)
    im = ax.pcolormesh(x, y, z, cmap=masked_cmap(regime), rasterized=True, **kw)
    fig.colorbar(im, ax=ax, label=label, pad=0.01, fraction=0.06)


def _outside_legend(fig: Figure, handles: list[Any], ncols: int = 4) -> None:
    fig.legend(handles=handles, loc="outside lower center", ncols=ncols, handlelength=2.2, columnspacing=1.2)


# --- robustness --------------------------------------------------------------------------------
#: The paper's Table "tab:acceptance_rates" (delta in %, hardening %, softening %), for comparison.
PAPER_ACCEPTANCE = {"hardening": {1.0: 97.1, 2.5: 63.1, 5.0: 4.0, 10.0: 0.4},
                    "softening": {1.0: 100.0, 2.5: 95.3, 5.0: 56.8, 10.0: 25.9}}

#: Fewer accepted samples than this: no RSD printed (a spread of a handful means little).
MIN_SAMPLES_RSD = 10


@figure("robustness")
def robustness(ds: xr.Dataset, out: Path) -> list[Path]:
    """Figs. "PerturbedHardening" / "PerturbedSoftening": profiles of the accepted samples
    (median and 5-95 % band), the reference, the accepted count per panel; then the acceptance
    rate against delta (Table "tab:acceptance_rates") and where the accepted peaks sit."""
    paths = []
    site = ds.site.values
    n_samples = int(ds.sizes["sample"])
    imp = _disordered_site(ds, ds.sizes["site"])
    for terms in ds.terms.values:
        for regime in ds.regime.values:
            sub = ds.sel(terms=terms, regime=regime)
            nd = sub.sizes["delta"]
            fig, axes = subplots(2, nd, figsize=(PAGE_IN, 3.9), sharex=True, squeeze=False)
            cm = cmap(regime)
            for j, d in enumerate(sub.delta.values):
                s = sub.sel(delta=d)
                acc = s.soliton.sel(rule="literal").values.astype(bool)
                k = int(acc.sum())
                for i, (name, raw, ref, lab) in enumerate((
                        ("u", s.u_amplitude, s.reference_u_amplitude, r"$\max_t |u_n|$"),
                        ("a", 2 * s.A_abs, 2 * s.reference_A_abs, r"$a_n = 2|A_n|$"))):
                    ax = axes[i, j]
                    x = raw.values[acc]
                    if k >= 1:
                        lo, med, hi = np.nanpercentile(x, [5, 50, 95], axis=0)
                        if k >= 2:
                            ax.fill_between(site, lo, hi, color=cm(0.6), alpha=0.35, lw=0)
                        ax.plot(site, med, color=cm(0.55), lw=1.3)
                    ax.plot(site, ref.values, color="k", lw=0.9, ls="--")
                    ax.axvline(imp, color="0.6", lw=0.5, ls=":")
                    r = s[f"rsd_{name}"].values
                    txt = f"$n = {k}$ of {n_samples}"
                    if k >= MIN_SAMPLES_RSD and np.any(np.isfinite(r)):
                        txt += f"\nRSD {np.nanmin(r):.3f}-{np.nanmax(r):.3f}"
                    ax.text(0.98, 0.97, txt, transform=ax.transAxes, ha="right", va="top", fontsize=7)
                    ax.set_ylim(bottom=0)
                    if j == 0:
                        ax.set_ylabel(lab)
                    if i == 0:
                        ax.set_title(rf"$\delta = {100 * d:g}\,\%$")
                    else:
                        ax.set_xlabel(SITE)
                    letter(ax, LETTERS[i * nd + j])
            _outside_legend(fig, [Line2D([], [], color=cm(0.55), lw=1.3, label="median of accepted samples"),
                                  Patch(color=cm(0.6), alpha=0.35, label="5-95 % of accepted samples"),
                                  Line2D([], [], color="k", lw=0.9, ls="--", label="nominal (no uncertainty)"),
                                  Line2D([], [], color="0.6", lw=0.5, ls=":", label=f"impurity, site {imp}")])
            paths += save(fig, out, f"robustness-{regime}-{terms}", ds)
    paths += _acceptance_figure(ds, out)
    paths += _peak_site_figure(ds, out)
    return paths


def _acceptance_figure(ds: xr.Dataset, out: Path) -> list[Path]:
    nt = ds.sizes["terms"]
    fig, axes = subplots(1, nt, figsize=(COLUMN_IN * (1 if nt == 1 else 2), 2.6), squeeze=False, sharey=True)
    n = int(ds.sizes["sample"])
    for j, terms in enumerate(ds.terms.values):
        ax = axes[0, j]
        for k, regime in enumerate(ds.regime.values):
            s = ds.sel(rule="literal", terms=terms, regime=regime)
            x = 100 * ds.delta.values * (1 + 0.03 * (k - 0.5))   # side by side, not on top
            rate = 100 * s.acceptance_rate.values
            err = np.vstack([rate - 100 * s.acceptance_ci_low.values, 100 * s.acceptance_ci_high.values - rate])
            ax.errorbar(x, rate, yerr=err, fmt="o-", color=colour(regime, 0.3 if regime == "hardening" else 0.6),
                        capsize=2, ms=3.5, lw=1, label=f"{regime}, this run ({n} samples)")
            pap = PAPER_ACCEPTANCE.get(str(regime), {})
            if pap:
                ax.plot(list(pap), list(pap.values()), "s", mfc="none", ms=4.5,
                        color=colour(regime, 0.3 if regime == "hardening" else 0.6), label=f"{regime}, paper")
        ax.set_xscale("log")
        ax.set_xticks(100 * ds.delta.values, [f"{100 * d:g}" for d in ds.delta.values])
        ax.set_xlabel(r"$\delta_\rho$ (%)")
        ax.set_ylim(-3, 103)
        ax.set_title(f"terms = {terms}")
        if j == 0:
            ax.set_ylabel("solitons preserved (%)")
        letter(ax, LETTERS[j])
    h, lab = axes[0, 0].get_legend_handles_labels()
    fig.legend(h, lab, loc="outside lower center", ncols=2)
    return save(fig, out, "robustness-acceptance", ds)


def _peak_site_figure(ds: xr.Dataset, out: Path) -> list[Path]:
    """Where the accepted samples peak (argmax_n |A_n|): at the impurity, or elsewhere."""
    nr, nd = ds.sizes["regime"], ds.sizes["delta"]
    fig, axes = subplots(nr, nd, figsize=(PAGE_IN, 1.5 * nr + 0.6), squeeze=False, sharex=True)
    N = ds.sizes["site"]
    imp = _disordered_site(ds, N)
    terms = ds.terms.values[0]
    bins = np.arange(N + 1) - 0.5
    for i, regime in enumerate(ds.regime.values):
        for j, d in enumerate(ds.delta.values):
            ax = axes[i, j]
            s = ds.sel(terms=terms, regime=regime, delta=d)
            acc = s.soliton.sel(rule="literal").values.astype(bool)
            A = s.A_abs.values[acc]
            peaks = np.nanargmax(A, axis=1) if A.size and np.all(np.any(np.isfinite(A), axis=1)) else np.array([], int)
            ax.hist(peaks, bins=bins, color=colour(regime, 0.5))
            ax.axvline(imp, color="k", lw=0.6, ls="--")
            at = int(np.sum(peaks == imp))
            ax.text(0.98, 0.95, f"{at} of {peaks.size} at site {imp}", transform=ax.transAxes, ha="right", va="top",
                    fontsize=7)
            ax.yaxis.set_major_locator(MaxNLocator(3, integer=True))
            ax.set_ylim(0, max(1, ax.get_ylim()[1]))
            if i == 0:
                ax.set_title(rf"$\delta = {100 * d:g}\,\%$")
            if i == nr - 1:
                ax.set_xlabel(r"site of $\max_n |A_n|$")
            if j == 0:
                ax.set_ylabel(f"{regime}\naccepted samples")
            letter(ax, LETTERS[i * nd + j])
    return save(fig, out, "robustness-peak-sites", ds)


def steady_only(values: npt.ArrayLike, status: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``values`` where the run met the steady-state criterion, NaN elsewhere (a line or marker plot
    then leaves those points out: an unconverged end state is not a result to draw)."""
    v = np.asarray(values, dtype=float)
    ok = _converged(status)
    return np.where(ok.reshape(ok.shape + (1,) * (v.ndim - ok.ndim)), v, np.nan)


def _gray_nonconverged(ax: Axes, x: npt.ArrayLike, status: npt.ArrayLike) -> None:
    """Shade the points that did not meet the steady-state criterion (the paper's gray region)."""
    bad = ~_converged(status)
    if not np.any(bad):
        return
    x = np.asarray(x, dtype=float)
    dx = float(np.abs(np.diff(x)).mean()) / 2 if x.size > 1 else 0.5
    for xi in x[bad]:
        ax.axvspan(xi - dx, xi + dx, color=NO_STEADY, alpha=0.6, lw=0, zorder=0)


# --- continuation branches (overlaid on the sweeps) ---------------------------------------------
_SPECIAL_MARKS = {0: ("o", "fold"), 1: ("*", "Hopf point"), 2: ("d", "branch point")}


def _special_y(th: np.ndarray, a: np.ndarray, nu: np.ndarray, x: float) -> float:
    """Amplitude of a special point on its branch: where the branch crosses its Theta with a
    change of stability (the branch is multivalued in Theta: interpolating on sorted Theta is wrong)."""
    best, y = np.inf, np.nan
    for i in range(len(th) - 1):
        if not (np.isfinite(th[i]) and np.isfinite(th[i + 1])):
            continue
        if (th[i] - x) * (th[i + 1] - x) <= 0 or nu[i] != nu[i + 1]:
            dist = abs(0.5 * (th[i] + th[i + 1]) - x) + (0.0 if nu[i] != nu[i + 1] else 1.0)
            if dist < best:
                w = 0.0 if th[i + 1] == th[i] else (x - th[i]) / (th[i + 1] - th[i])
                best, y = dist, float(a[i] + np.clip(w, 0, 1) * (a[i + 1] - a[i]))
    return y


def draw_branch(ax: Axes, ds: xr.Dataset, case: str, color: Any = "k", specials: bool = True) -> None:
    """One continuation branch: stable solid, unstable dashed, special points marked."""
    s = ds.sel(case=case)
    th, a, nu = s.Theta.values, s.u_amplitude.values, s.n_unstable.values
    ax.plot(th, np.where(nu == 0, a, np.nan), "-", color=color, lw=0.9)
    ax.plot(th, np.where(nu > 0, a, np.nan), "--", color=color, lw=0.7, dashes=(3, 1.5))
    if not specials:
        return
    for j in range(ds.sizes["special"]):
        kind = int(s.special_kind.values[j])
        if kind < 0 or kind == 2:   # branch points sit on the folds (a detector artefact): not drawn
            continue
        x = float(s.special_Theta.values[j])
        ax.plot([x], [_special_y(th, a, nu, x)], _SPECIAL_MARKS[kind][0], color=color, mfc="white",
                ms=4 if kind == 0 else 5, mew=0.7, zorder=5)


def branch_handles(color: Any = "k") -> list[Any]:
    return [Line2D([], [], color=color, lw=0.9, label="continuation, stable"),
            Line2D([], [], color=color, lw=0.7, ls="--", dashes=(3, 1.5), label="continuation, unstable"),
            Line2D([], [], marker="o", ls="", color=color, mfc="white", label="fold"),
            Line2D([], [], marker="*", ls="", color=color, mfc="white", ms=5, label="Hopf point")]


def _open_sibling(out: Path, name: str) -> xr.Dataset | None:
    p = Path(out) / f"{name}.zarr"
    if not p.exists():
        return None
    from .store import open_zarr
    return open_zarr(p)


# --- disorder sweep ------------------------------------------------------------------------------
@figure("disorder-sweep")
def disorder_sweep(ds: xr.Dataset, out: Path) -> list[Path]:
    """Figs. "Prova_de_soliton" / "prova_de_solitonIMPpos": per column one sweep, (a, c)
    disorder, (b, d) Theta; rows: heat map of the up sweep, of the down sweep, and the
    disordered site's amplitude of both with the continuation branches (``continuation.zarr``
    of the same folder) overlaid on the Theta sweeps."""
    cont = _open_sibling(out, "continuation")
    paths = []
    N = ds.sizes["site"]
    site = _disordered_site(ds, N)
    cfg = _config(ds)
    for pol in ds.polarity.values:
        nreg = ds.sizes["regime"]
        fig, axes = subplots(3, 2 * nreg, figsize=(PAGE_IN, 5.6), squeeze=False, sharex="col")
        overlaid = False
        for ir, reg in enumerate(ds.regime.values):
            for jp, panel in enumerate(("disorder", "Theta")):
                col = 2 * ir + jp
                sub = ds.sel(regime=reg, polarity=pol)
                x = sub.disorder.values if panel == "disorder" else sub.Theta.values
                xlabel = rf"$f({site})/\omega_0^2$" if panel == "disorder" else THETA
                for row, d in enumerate(("up", "down")):
                    s = sub.sel(direction=d)
                    ax = axes[row, col]
                    _heatmap(fig, ax, x, ds.site.values, s[f"{panel}_sweep_u_amplitude"].values.T,
                             _converged(s[f"{panel}_sweep_status"].values)[None, :], reg,
                             r"$\max_t|u_n|$" if col == 2 * nreg - 1 else "")
                    arrow = "\u2192" if (d == "up") == (x[-1] >= x[0]) else "\u2190"
                    corner(ax, f"sweep {d} {arrow}")
                    if col == 0:
                        ax.set_ylabel(SITE)
                    if row == 0:
                        ax.set_title(f"{reg}, " + ("disorder" if panel == "disorder" else r"$\Theta$"))
                        letter(ax, LETTERS[col])
                ax2 = axes[2, col]
                cm = cmap(reg)
                if panel == "Theta" and cont is not None and pol == "negative":
                    for c in (f"chain-{reg}-up", f"chain-{reg}-down"):
                        if c in [str(v) for v in cont.case.values]:
                            draw_branch(ax2, cont, c, color="0.25")
                            overlaid = True
                for d, shade in (("up", 0.25), ("down", 0.7)):
                    # The markers point the way the sweep went (up: grid order).
                    mk = ">" if (d == "up") == (x[-1] >= x[0]) else "<"
                    s = sub.sel(direction=d)
                    ax2.plot(x, steady_only(s[f"{panel}_sweep_u_amplitude"].values[:, site],
                                            s[f"{panel}_sweep_status"].values),
                             "-", marker=mk, color=cm(shade), ms=3.5, lw=0.6, zorder=3)
                st = np.where(_converged(sub.sel(direction="up")[f"{panel}_sweep_status"].values)
                              & _converged(sub.sel(direction="down")[f"{panel}_sweep_status"].values),
                              int(Status.CONVERGED), int(Status.NOT_CONVERGED))
                _gray_nonconverged(ax2, x, st)
                ax2.set_xlabel(xlabel)
                ax2.xaxis.set_major_locator(MaxNLocator(3 if panel == "disorder" else 4))
                if col == 0:
                    ax2.set_ylabel(rf"$\max|u_{{{site}}}|$")
        handles = [Line2D([], [], color="0.25", marker=">", lw=0.6, label="time domain, sweep up (dark)"),
                   Line2D([], [], color="0.65", marker="<", lw=0.6, label="time domain, sweep down (light)"),
                   no_steady_handle()]
        if overlaid:
            handles += branch_handles("0.25")
        _outside_legend(fig, handles, ncols=4)
        paths += save(fig, out, f"disorder-sweep-{pol}", ds)
    del cfg
    return paths


# --- time evolution ------------------------------------------------------------------------------
@figure("time-evolution")
def time_evolution(ds: xr.Dataset, out: Path) -> list[Path]:
    """Fig. "Timeevo": |A_n(t)| maps (a, c, e) and the late-window profiles (b, d, f)."""
    nT = ds.sizes["Theta"]
    cfg = _config(ds)
    regime = str(cfg.get("regime", "softening"))
    fig, axes = subplots(nT, 2, figsize=(PAGE_IN, 1.9 * nT + 0.4), squeeze=False, gridspec_kw={"width_ratios": [3, 1]})
    cm = cmap(regime)
    t = ds.time.values
    late = t >= t[-1] * (1 - float(cfg.get("late_fraction", 0.3)))
    for i, Th in enumerate(ds.Theta.values):
        s = ds.sel(Theta=Th)
        ax = axes[i, 0]
        z = s.A_abs.values
        # The colour scale is set by the late window: the start-up transient would wash it out.
        vmax = float(np.nanmax(z[late])) if np.any(np.isfinite(z[late])) else None
        im = ax.pcolormesh(t, ds.site.values, z.T, cmap=cm, vmin=0, vmax=vmax, rasterized=True)
        fig.colorbar(im, ax=ax, label=r"$|A_n(t)|$", extend="max", pad=0.01)
        ax.set_title(rf"{regime}, $\Theta = {Th:g}$: {_status_label(s.status)}")
        ax.set_ylabel(SITE)
        if i == nT - 1:
            ax.set_xlabel(r"$t = \omega_0 t_{\mathrm{phys}}$ (dimensionless)")
        letter(ax, LETTERS[2 * i])
        ax2 = axes[i, 1]
        ax2.fill_between(ds.site.values, s.late_min.values, s.late_max.values, color=cm(0.6), alpha=0.45, lw=0)
        ax2.plot(ds.site.values, s.final_A_abs.values, color=cm(0.1), lw=1)
        if i == nT - 1:
            ax2.set_xlabel(SITE)
        ax2.set_ylabel(r"$|A_n|$")
        ax2.set_ylim(bottom=0)
        letter(ax2, LETTERS[2 * i + 1])
    _outside_legend(fig, [Patch(color=cm(0.6), alpha=0.45, label="late window, min-max"),
                          Line2D([], [], color=cm(0.1), label=r"$t = t_{\max}$")], ncols=2)
    return save(fig, out, "time-evolution", ds)


def json_regime(ds: xr.Dataset) -> str:
    return str(_config(ds).get("regime", "softening"))


# --- saturation ------------------------------------------------------------------------------------
@figure("saturation")
def saturation(ds: xr.Dataset, out: Path) -> list[Path]:
    """Figs. "HardeningFig5" / "SofteningFig5": log10 E_c at the disordered site over (Theta, N),
    one panel per C_l^(1). Rows are the computed N only (one row each, nothing extrapolated)."""
    paths = []
    Ns = ds.N.values
    yy = np.arange(len(Ns))
    for reg in ds.regime.values:
        nC = ds.sizes["C_l1"]
        fig, axes = subplots(1, nC, figsize=(PAGE_IN if nC > 1 else COLUMN_IN, 2.8), squeeze=False, sharey=True)
        s = ds.sel(regime=reg)
        Th = s.Theta.values
        finite = s.log10_E_c.values[_converged(s.status.values)]
        vmin, vmax = (float(np.nanmin(finite)), float(np.nanmax(finite))) if finite.size else (None, None)
        for j, C in enumerate(ds.C_l1.values):
            ax = axes[0, j]
            z = s.log10_E_c.sel(C_l1=C).values
            ok = _converged(s.status.sel(C_l1=C).values)
            _heatmap(fig, ax, Th, yy, z, ok, reg, r"$\log_{10} E_c$" if j == nC - 1 else "", vmin=vmin, vmax=vmax)
            ax.set_yticks(yy, [str(int(n)) for n in Ns])
            if len(Ns) > 12:
                for k, lab in enumerate(ax.get_yticklabels()):
                    lab.set_visible(k % 2 == 0)
            ax.set_xlabel(THETA)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            if j == 0:
                ax.set_ylabel(r"oscillators $N$")
            ax.set_title(rf"{reg}, $C_l^{{(1)}} = {100 * C:g}\,\%\,\omega_0^2$")
            letter(ax, LETTERS[j])
        _outside_legend(fig, [no_steady_handle()], ncols=1)
        paths += save(fig, out, f"saturation-{reg}", ds)
    return paths


# --- one-dof -------------------------------------------------------------------------------------
def _branch_curves(th: np.ndarray, y: np.ndarray, st: np.ndarray, br: np.ndarray,
                   folds: list[tuple[float, float]]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per branch label: (Theta, y, stable) sorted in Theta, closed at the folds it starts or ends at."""
    out = []
    span = float(np.nanmax(th) - np.nanmin(th)) if np.any(np.isfinite(th)) else 1.0
    for lab in np.unique(br[br >= 0]):
        i, j = np.nonzero(br == lab)
        order = np.argsort(th[i])
        t, v, s = th[i][order], y[i, j][order], st[i, j][order].astype(float)
        for ft, fy in folds:
            if abs(t[0] - ft) < 1e-6 * span:
                t, v, s = np.r_[ft, t], np.r_[fy, v], np.r_[s[0], s]
            if abs(t[-1] - ft) < 1e-6 * span:
                t, v, s = np.r_[t, ft], np.r_[v, fy], np.r_[s, s[-1]]
        out.append((t, v, s))
    return out


def _plot_by_stability(ax: Axes, t: np.ndarray, v: np.ndarray, s: np.ndarray, color: Any) -> None:
    """Stable runs solid, unstable runs dashed; consecutive runs share their end point."""
    start = 0
    for k in range(1, len(t) + 1):
        if k == len(t) or s[k] != s[start]:
            seg = slice(start, min(k + 1, len(t)))
            if s[start] > 0:
                ax.plot(t[seg], v[seg], "-", color=color, lw=1.2)
            else:
                ax.plot(t[seg], v[seg], "--", color=color, lw=0.9, dashes=(3, 1.5))
            start = k


@figure("one-dof")
def one_dof(ds: xr.Dataset, out: Path) -> list[Path]:
    """Fig. "1DOF": u amplitude, a and gamma against Theta, (a)-(c) hardening, (d)-(f) softening;
    every branch from the polynomial roots on a fold-refined grid, stable solid, unstable dashed,
    folds marked; squares: the full equation integrated from points of the analytic curve."""
    nr = ds.sizes["regime"]
    cfg = _config(ds)
    fig, axes = subplots(nr, 3, figsize=(PAGE_IN, 2.1 * nr + 0.4), squeeze=False, sharex=True)
    traced = "trace_Theta" in ds
    for i, reg in enumerate(ds.regime.values):
        s = ds.sel(regime=reg)
        cm = cmap(reg)
        col = cm(0.3 if reg == "hardening" else 0.55)
        if traced:
            th = s.trace_Theta.values
            keep = np.isfinite(th)
            th = th[keep]
            get = {v: s[f"trace_{v}"].values[keep] for v in ("u_amplitude", "a", "gamma", "stable", "branch")}
            fth = s.fold_Theta.values
            fmask = np.isfinite(fth)
        else:
            th = ds.Theta.values
            get = {v: s[v].values for v in ("u_amplitude", "a", "gamma", "stable", "branch")}
            fmask = np.zeros(0, bool)
            fth = np.zeros(0)
        F = cfg.get(f"F_{reg}")
        for j, (var, lab) in enumerate((("u_amplitude", r"$\max_t |u|$"), ("a", r"$a$"), ("gamma", r"$\gamma$ (rad)"))):
            ax = axes[i, j]
            y = get[var]
            if var == "gamma":
                y = np.where(np.isfinite(y), np.mod(y + np.pi, 2 * np.pi) - np.pi, np.nan)
            folds = [(float(t), float(v)) for t, v in zip(fth[fmask], s[f"fold_{var}"].values[fmask], strict=True)] \
                if traced else []
            for t, v, st in _branch_curves(th, y, get["stable"], get["branch"], folds):
                _plot_by_stability(ax, t, v, st, col)
            for ft, fy in folds:
                ax.plot([ft], [fy], "o", color="k", mfc="white", ms=3.5, mew=0.7, zorder=5)
            if var == "u_amplitude":
                ok = s.validation_status.values == int(Status.COMPLETED)
                ax.plot(s.validation_Theta.values[ok], s.validation_u_numeric.values[ok], "ks", ms=3.5, mfc="none",
                        mew=0.7, zorder=6)
            ax.set_ylabel(lab)
            ax.set_title(f"{reg}" + (f", $F = {F:g}$ m/s$^2$" if F is not None else ""))
            if i == nr - 1:
                ax.set_xlabel(THETA)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            letter(ax, LETTERS[3 * i + j])
    _outside_legend(fig, [Line2D([], [], color="0.3", lw=1.2, label="stable"),
                          Line2D([], [], color="0.3", lw=0.9, ls="--", dashes=(3, 1.5), label="unstable"),
                          Line2D([], [], marker="o", ls="", color="k", mfc="white", label="fold"),
                          Line2D([], [], marker="s", ls="", color="k", mfc="none", label="full equation from the curve")])
    return save(fig, out, "one-dof", ds)


# --- validation ----------------------------------------------------------------------------------
def validation_flags(s: xr.Dataset) -> dict[str, bool]:
    """Which runs of one (regime, F) met the steady-state criterion."""
    return {m: bool(_converged(s[f"{m}_status"].values)) for m in ("lattice", "order1", "order2")}


@figure("validation")
def validation(ds: xr.Dataset, out: Path) -> list[Path]:
    """Figs. "ValidationHardening" / "ValidationSoftening": one panel per F, (a)-(c); and the
    appendix Fig. "validação_soliton_num" (order-2 surface, lattice points)."""
    paths = []
    site = ds.site.values
    for reg in ds.regime.values:
        nF = ds.sizes["F"]
        fig, axes = subplots(nF, 1, figsize=(COLUMN_IN, 1.55 * nF + 0.6), squeeze=False, sharex=True)
        cm = cmap(reg)
        for j, F in enumerate(ds.F.values):
            s = ds.sel(regime=reg, F=F)
            ok = validation_flags(s)
            ax = axes[j, 0]
            ax.plot(site, s.lattice_u.values, "ks", ms=3, mfc="none", mew=0.6)
            ax.plot(site, s.order1_u.values, "-", color=cm(0.2), lw=1.1)
            ax.plot(site, s.order2_u.values, "--", color=cm(0.65), lw=1.1)
            notes = []
            for m, key, name in (("order1", "rmse_eps", r"$\varepsilon$"), ("order2", "rmse_eps2", r"$\varepsilon^2$")):
                if ok["lattice"] and ok[m]:
                    notes.append(f"RMSE {name} {float(s[key]):.4f}")
                else:
                    notes.append(f"RMSE {name} n/a")
            bad = [m.replace("order", "order ") for m, good in ok.items() if not good]
            line = ", ".join(notes)
            if bad:
                line = "no steady state: " + ", ".join(bad) + " (RMSE withheld)"
                ax.set_facecolor("0.93")
            ax.set_title(f"{reg}, $F = {F:g}$ m/s$^2$\n{line}")
            ax.set_ylabel(r"$\max_t|u_n|$")
            letter(ax, LETTERS[j])
        axes[-1, 0].set_xlabel(SITE)
        _outside_legend(fig, [Line2D([], [], marker="s", ls="", color="k", mfc="none", label="lattice from rest"),
                              Line2D([], [], color=cm(0.2), label="order 1"),
                              Line2D([], [], color=cm(0.65), ls="--", label="order 2")], ncols=3)
        paths += save(fig, out, f"validation-{reg}", ds)
    # Appendix: the order-2 solution continued in Theta, lattice points from rest.
    fig, ax = subplots(figsize=(COLUMN_IN, 2.6))
    reg = str(_config(ds).get("surface_regime", "hardening"))
    z = ds.surface_order2_u.values
    good = _converged(ds.surface_order2_status.values)[:, None] if "surface_order2_status" in ds \
        else np.ones((z.shape[0], 1), bool)
    _heatmap(fig, ax, ds.surface_Theta.values, site, z.T, np.broadcast_to(good, z.shape).T, reg,
             r"$\max_t|u_n|$, order 2 (continued in $\Theta$)")
    lat = ds.surface_lattice_u.values
    for i, th in enumerate(ds.surface_Theta.values):
        if np.all(np.isfinite(lat[i])):
            err = np.max(np.abs(lat[i] - z[i]))
            n_pk = site[np.argmax(lat[i])]
            ax.plot([th], [n_pk], "ks", ms=4, mfc="none", mew=0.8)
            ax.annotate(f"{err:.3f}", (th, n_pk), fontsize=7, xytext=(3, 4), textcoords="offset points")
    ax.set_xlabel(THETA)
    ax.set_ylabel(SITE)
    ax.set_title(f"{reg}: squares = lattice peak site,\nlabel = max$_n$ |lattice - order 2|")
    _outside_legend(fig, [no_steady_handle()], ncols=1)
    return paths + save(fig, out, "validation-surface", ds)


# --- disorder toggle -----------------------------------------------------------------------------
@figure("disorder-toggle")
def disorder_toggle(ds: xr.Dataset, out: Path) -> list[Path]:
    """Fig. "TimeResponse": disorder on and off, (a) hardening, (b) softening; below each map
    the perturbed oscillator's response."""
    cfg = _config(ds)
    nr = ds.sizes["regime"]
    fig, axes = subplots(2, nr, figsize=(PAGE_IN, 4.2), squeeze=False, gridspec_kw={"height_ratios": [2, 1]},
                         sharex="col")
    N = ds.sizes["site"]
    probe = _disordered_site(ds, N)
    on, off = cfg.get("on_period"), cfg.get("off_period")
    for j, reg in enumerate(ds.regime.values):
        s = ds.sel(regime=reg)
        ax = axes[0, j]
        env = s.envelope.values
        per = ds.period.values
        # The colour scale comes from the periods after the disorder is switched on: the
        # start-up transient from rest would wash out the localization.
        after = per >= (on if on is not None else 0)
        fin = env[after][np.isfinite(env[after])]
        vmin, vmax = (float(fin.min()), float(fin.max())) if fin.size else (None, None)
        im = ax.pcolormesh(per, ds.site.values, env.T, cmap=cmap(reg), vmin=vmin, vmax=vmax, rasterized=True)
        fig.colorbar(im, ax=ax, label=r"$\max |u_n|$ per period", extend="both", pad=0.01)
        for p in (on, off):
            if p is not None:
                ax.axvline(p, color="w", ls="--", lw=0.8)
        ax.set_xlim(per[0], per[-1])
        Th = cfg.get(f"Theta_{reg}")
        ax.set_title(f"{reg}, $\\Theta = {Th}$")
        ax.set_ylabel(SITE)
        letter(ax, LETTERS[j])
        ax2 = axes[1, j]
        T = 2 * np.pi / float(Th if Th else 1 / 3)
        ax2.plot(s.t_probe.values / T, s.u_probe.values, color=colour(reg, 0.6), lw=0.25, rasterized=True)
        ax2.plot(per + 0.5, env[:, probe], color=colour(reg, 0.1), lw=0.9)
        ax2.set_xlabel("forcing periods")
        ax2.set_ylabel(rf"$u_{{{probe}}}$ (dimensionless)")
    _outside_legend(fig, [Line2D([], [], color="0.5", lw=0.4, label=f"$u_{{{probe}}}(t)$"),
                          Line2D([], [], color="0.1", lw=0.9, label=f"max $|u_{{{probe}}}|$ per period"),
                          Line2D([], [], color="0.5", ls="--", lw=0.8,
                                 label=f"disorder $f({probe}) = {cfg.get('disorder')}\\,\\omega_0^2$ on at period {on}, "
                                       f"off at {off}")], ncols=3)
    return save(fig, out, "disorder-toggle", ds)


# --- nonlinear coupling --------------------------------------------------------------------------
def coupling_spread(ds: xr.Dataset, regime: str) -> float:
    """Largest relative difference of the disordered site's amplitude between the C_nl values
    (converged points only): the figure says so when the curves coincide."""
    s = ds.sel(regime=regime)
    site = _disordered_site(ds, ds.sizes["site"])
    u = s.u_amplitude.isel(site=site).values          # (C_nl1, Theta) or (Theta, C_nl1)
    if s.u_amplitude.isel(site=site).dims[0] != "C_nl1":
        u = u.T
    ok = np.all(_converged(s.status.transpose("C_nl1", ...).values), axis=0)
    if not np.any(ok):
        return float("nan")
    u = u[:, ok]
    return float(np.nanmax((np.nanmax(u, axis=0) - np.nanmin(u, axis=0)) / np.nanmax(np.abs(u), axis=0)))


@figure("nonlinear-coupling")
def nonlinear_coupling(ds: xr.Dataset, out: Path) -> list[Path]:
    """Figs. "ParamKnlNH" / "ParamKnlNS": heat maps over (Theta, n) per C_nl^(1), and the
    disordered site's amplitude against Theta for every C_nl^(1)."""
    paths = []
    site_d = _disordered_site(ds, ds.sizes["site"])
    for reg in ds.regime.values:
        s = ds.sel(regime=reg)
        nC = ds.sizes["C_nl1"]
        fig, axes = subplots(1, nC + 1, figsize=(PAGE_IN, 2.6), squeeze=False)
        Th = s.Theta.values
        for j, C in enumerate(ds.C_nl1.values):
            ax = axes[0, j]
            st = s.status.sel(C_nl1=C).values
            _heatmap(fig, ax, Th, ds.site.values, s.u_amplitude.sel(C_nl1=C).transpose("site", ...).values,
                     _converged(st)[None, :], reg, r"$\max_t|u_n|$" if j == nC - 1 else "")
            ax.set_title(rf"$C_{{nl}}^{{(1)}} = {C:g}\,\beta$")
            ax.set_xlabel(THETA)
            ax.xaxis.set_major_locator(MaxNLocator(3))
            if j == 0:
                ax.set_ylabel(SITE)
            letter(ax, LETTERS[j])
        ax = axes[0, -1]
        for j, C in enumerate(ds.C_nl1.values):
            ax.plot(Th, steady_only(s.u_amplitude.sel(C_nl1=C).isel(site=site_d).values, s.status.sel(C_nl1=C).values),
                    "o-", ms=3 + 1.5 * (nC - 1 - j),
                    mfc="none", lw=0.8, color=cmap(reg)(0.1 + 0.75 * j / max(nC - 1, 1)),
                    label=rf"$C_{{nl}}^{{(1)}} = {C:g}\,\beta$")
        _gray_nonconverged(ax, Th, np.where(np.all(_converged(s.status.transpose("C_nl1", ...).values), axis=0),
                                            int(Status.CONVERGED), int(Status.NOT_CONVERGED)))
        spread = coupling_spread(ds, str(reg))
        note = []
        if np.isfinite(spread) and spread < 0.01:
            # Why they coincide: C_nl^(1) <= 0.02 beta is 2 % of the on-site cubic term and acts
            # only on the differences u_n - u_m, which are small outside the localized core.
            note = [Patch(color="none", label=f"curves coincide to {100 * spread:.2g} % (steady states): "
                          rf"$C_{{nl}}^{{(1)}} \leq {float(np.max(ds.C_nl1.values)):g}\,\beta$ acts on $u_n - u_m$ only")]
        ax.set_xlabel(THETA)
        ax.xaxis.set_major_locator(MaxNLocator(3))
        ax.set_ylabel(rf"$\max_t|u_{{{site_d}}}|$")
        letter(ax, LETTERS[nC])
        h, lab = ax.get_legend_handles_labels()
        _outside_legend(fig, h + [no_steady_handle()] + note, ncols=min(len(h) + 1, 5))
        paths += save(fig, out, f"nonlinear-coupling-{reg}", ds)
    return paths


# --- continuation --------------------------------------------------------------------------------
@figure("continuation")
def continuation(ds: xr.Dataset, out: Path) -> list[Path]:
    """Beyond the paper: branches of the isolated oscillator and of the chain, stable solid,
    unstable dashed, folds and Hopf points marked; the time-domain Theta sweeps of the same folder
    (``disorder-sweep.zarr``) overlaid when present."""
    sweep = _open_sibling(out, "disorder-sweep")
    cases = [str(c) for c in ds.case.values]
    groups: dict[str, list[str]] = {}
    for c in cases:
        key = "one-dof" if c.startswith("one-dof") else c.split("-")[1]
        groups.setdefault(key, []).append(c)
    fig, axes = subplots(1, len(groups), figsize=(PAGE_IN, 2.6), squeeze=False)
    for k, (ax, (key, cs)) in enumerate(zip(axes[0], groups.items(), strict=True)):
        cm = cmap("softening" if key == "softening" else "hardening")
        for ic, c in enumerate(cs):
            draw_branch(ax, ds, c, color=cm(0.15 + 0.45 * ic))
            st = _status_label(ds.status.sel(case=c).values)
            if st != "completed":
                th = ds.Theta.sel(case=c).values
                ax.text(0.02, 0.97 - 0.08 * ic, f"{c}: {st} at $\\Theta = {np.nanmin(th) if 'down' in c else np.nanmax(th):.4f}$",
                        transform=ax.transAxes, fontsize=7, va="top", color="#c00000")
        if sweep is not None and key in [str(r) for r in sweep.regime.values] \
                and "negative" in [str(x) for x in sweep.polarity.values]:
            sw = sweep.sel(regime=key, polarity="negative")
            site = _disordered_site(sweep, sw.sizes["site"])
            for d, mk in (("up", ">"), ("down", "<")):
                ax.plot(sw.Theta.values, steady_only(sw.Theta_sweep_u_amplitude.sel(direction=d).values[:, site],
                                                     sw.Theta_sweep_status.sel(direction=d).values),
                        mk, color="0.4", ms=3.5, mfc="none", mew=0.6)
        ax.set_xlabel(THETA)
        ax.xaxis.set_major_locator(MaxNLocator(4))
        if k == 0:
            ax.set_ylabel("u amplitude at the disordered site")
        ax.set_title({"one-dof": "isolated oscillator (hardening)"}.get(key, f"chain, {key}"))
        letter(ax, LETTERS[k])
    handles = branch_handles("0.25")
    if sweep is not None:
        handles += [Line2D([], [], marker=">", ls="", color="0.4", mfc="none", label="time domain, sweep up"),
                    Line2D([], [], marker="<", ls="", color="0.4", mfc="none", label="time domain, sweep down")]
    _outside_legend(fig, handles, ncols=3)
    return save(fig, out, "continuation", ds)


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
        paths += save(fig, out, "bifurcation-overlay", ds)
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
        paths += save(fig, out, "bifurcation-fold-curves", ds)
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
        paths += save(fig, out, "bifurcation-coexistence", ds)
    return paths
