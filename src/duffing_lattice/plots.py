"""Figures of the paper, drawn from stored Datasets only (never from in-memory results).

Colour convention of the paper: viridis for hardening, plasma for softening. Every figure is
written as PNG and PDF through a temporary name and a rename.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

CMAPS = {"hardening": "viridis", "softening": "plasma"}


def cmap(regime: str):
    return plt.get_cmap(CMAPS.get(str(regime), "viridis"))


def colour(regime: str, x: float = 0.35):
    return cmap(regime)(x)


def save(fig, out: Path, stem: str) -> list[Path]:
    """PNG (150 dpi) and PDF, each written to a temporary file and renamed."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        final = out / f"{stem}.{ext}"
        fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{stem}.", suffix=f".{ext}")
        os.close(fd)
        fig.savefig(tmp, dpi=150, bbox_inches="tight", format=ext)
        os.replace(tmp, final)
        paths.append(final)
    plt.close(fig)
    return paths


FIGURES: dict[str, Callable[[xr.Dataset, Path], list[Path]]] = {}


def figure(name: str):
    def deco(fn):
        FIGURES[name] = fn
        return fn
    return deco


def figures(ds: xr.Dataset, out: Path) -> list[Path]:
    """All figures of a stored study Dataset (dispatch on its ``study`` attribute)."""
    name = ds.attrs.get("study")
    fn = FIGURES.get(name)
    return fn(ds, Path(out)) if fn else []


# --- robustness --------------------------------------------------------------------------------
@figure("robustness")
def robustness(ds: xr.Dataset, out: Path) -> list[Path]:
    paths = []
    site = ds.site.values
    for terms in ds.terms.values:
        for regime in ds.regime.values:
            sub = ds.sel(terms=terms, regime=regime)
            nd = sub.sizes["delta"]
            fig, axes = plt.subplots(2, nd, figsize=(3.2 * nd, 5.6), sharex=True, squeeze=False)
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
