"""plots and report: no import side effects, one registry without silent gaps, atomic umask writes."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

from duffing_lattice import plots, report
from duffing_lattice.errors import StoreError


def test_import_selects_no_backend_and_no_pyplot():
    code = ("import sys, matplotlib\n"
            "def no(*a, **k):\n    raise AssertionError('matplotlib.use called at import')\n"
            "matplotlib.use = no\n"
            "import duffing_lattice.plots, duffing_lattice.report, duffing_lattice.cli\n"
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'\n"
            "print('ok')\n")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "ok"


def test_every_study_has_figures_and_unknown_ones_raise():
    from duffing_lattice.studies import STUDIES
    assert sorted(plots.FIGURES) == sorted(STUDIES)
    with pytest.raises(StoreError, match="no figures for study 'one-dofs'.*did you mean 'one-dof'"):
        plots.figures(xr.Dataset(attrs={"study": "one-dofs"}), "unused")
    with pytest.raises(StoreError, match="no figures for study ''"):
        plots.figures(xr.Dataset(), "unused")


def test_colour_maps_of_the_paper():
    assert plots.CMAPS == {"hardening": "viridis", "softening": "plasma"}
    assert plots.cmap("hardening").name == "viridis" and plots.cmap(1).name == "viridis"
    assert plots.cmap("softening").name == "plasma" and plots.cmap(-1).name == "plasma"


@pytest.fixture
def umask_027():
    old = os.umask(0o027)
    yield 0o640
    os.umask(old)


def test_save_is_atomic_and_respects_the_umask(tmp_path, umask_027):
    fig, ax = plots.subplots(figsize=(2, 2))
    ax.plot([0, 1], [0, 1])
    paths = plots.save(fig, tmp_path / "figs", "line")
    assert [p.name for p in paths] == ["line.png", "line.pdf"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[1].read_bytes()[:5] == b"%PDF-"
    for p in paths:
        assert (p.stat().st_mode & 0o777) == umask_027
    assert sorted(os.listdir(tmp_path / "figs")) == ["line.pdf", "line.png"]    # no temporary left


def test_report_files_are_atomic_and_respect_the_umask(tmp_path, umask_027):
    ds = xr.Dataset({"status": (("sample",), np.array([0, 0, 4, 9], dtype=np.int8), {"flag_meanings": "x"})})
    assert report.status_counts(ds) == {"converged": 2, "diverged": 1, "9": 1}
    entries = [{"name": "one-dof", "title": "t", "caption": "c", "figures": [], "tables": [], "wall_s": 1.0,
                "statuses": {"converged": 2}, "attrs": {"package_version": "0", "config": "{}"}}]
    paths = report.write_report(entries, tmp_path)
    assert [p.name for p in paths] == ["report.md", "report.html"]
    for p in paths:
        assert (p.stat().st_mode & 0o777) == umask_027
    assert "# duffing-lattice" in paths[0].read_text()


# --- issue 12: labels, masks, the paper's figures ------------------------------------------------
@pytest.mark.parametrize("value, quick", [(1, True), (True, True), ("true", True), (0, False), (False, False),
                                          ("no", False), (None, False)])
def test_quick_is_read_defensively(value, quick):
    assert plots.is_quick({} if value is None else {"quick": value}) is quick


def test_quick_figures_are_stamped_and_carry_their_paper_number(tmp_path):
    for quick in (True, False):
        fig, ax = plots.subplots(figsize=(2, 2))
        ax.plot([0, 1], [0, 1])
        plots.save(fig, tmp_path, "one-dof", xr.Dataset(attrs={"quick": int(quick)}))
        texts = [t.get_text() for t in fig.texts]
        assert any("Fig. 4" in t and "1DOF" in t for t in texts)
        assert any("QUICK RUN" in t for t in texts) is quick


def test_paper_figures_are_numbered_in_order_and_cover_every_study_figure():
    numbers = {}
    for stem, pf in plots.PAPER_FIGURES.items():
        numbers.setdefault(pf.label, pf.number)
        assert numbers[pf.label] == pf.number, stem         # one number per label
    figs = sorted(int(n.split()[1]) for n in set(numbers.values()) if n.startswith("Fig."))
    assert figs == list(range(2, 16))                       # Fig. 1 is the model sketch
    assert plots.paper_figure("disorder-sweep-negative").label == "Prova_de_soliton"
    assert plots.paper_figure("time-evolution.png").number == "Fig. 15"
    paper = Path(__file__).resolve().parents[1] / "shared" / "paper" / "paper.tex"
    for candidate in (paper, Path("/work/shared/paper/paper.tex")):
        if candidate.exists():
            import re
            labels = re.findall(r"\\begin\{figure\*?\}.*?\\label\{([^}]*)\}", candidate.read_text(), re.S)
            assert [f"Fig. {i + 1}" for i in range(len(labels))] == [
                "Fig. 1"] + [numbers[lab] for lab in labels[1:]]
            break


def test_heat_maps_grey_out_cells_without_a_steady_state():
    fig, ax = plots.subplots(figsize=(2, 2))
    z = np.arange(6.0).reshape(2, 3)
    ok = np.array([[True, False, True]])
    plots._heatmap(fig, ax, [0.1, 0.2, 0.3], [0, 1], z, ok, "softening", "u")
    mesh = ax.collections[0]
    arr = np.ma.masked_invalid(mesh.get_array()).reshape(2, 3)
    assert arr.mask[:, 1].all() and not arr.mask[:, [0, 2]].any()
    assert mesh.get_cmap().get_bad()[:3] == pytest.approx((0.78, 0.78, 0.78))


def test_one_dof_grid_resolves_the_hardening_bistable_window():
    from duffing_lattice.analysis.one_dof import find_folds, fold_points, fold_refined_grid, frequency_response
    from duffing_lattice.cases import preset
    chain = preset("one-dof-hardening")
    grid, folds = fold_refined_grid(chain, 0.30, 0.36, 241, a_max=5.0)
    assert folds == pytest.approx([0.3413792031, 0.3415187125], abs=1e-8)
    assert folds == pytest.approx(find_folds(chain, 0.3410, 0.3420, a_max=5.0), abs=1e-9)
    inside = grid[(grid > folds[0]) & (grid < folds[1])]
    assert inside.size >= 10                                  # the 241-point grid alone has none
    fr = frequency_response(chain, inside.tolist(), a_max=5.0)
    assert np.all(fr.n_roots == 3) and np.all(fr.stable[:, 1] == 0)  # the middle branch is unstable
    pts = fold_points(chain, folds, a_max=5.0)
    assert [round(p[3], 2) for p in pts] == [2.5, 2.73]     # u at the folds: the peak continuation finds


def test_the_softening_continuation_reaches_its_interval_end_in_quick_mode():
    from duffing_lattice.studies import get_study
    cfg = get_study("continuation").config(quick=True)
    # chain-softening-down needs 725 points from 0.332 to 0.300 (measured, ds = 0.0005).
    assert cfg.max_points >= 800 and cfg.Theta_range_softening[0] == 0.30


@pytest.mark.parametrize("study, cfg, status_vars", [
    ("disorder-sweep", {"n_disorder": 3, "n_Theta": 3, "polarities": ["negative"], "regimes": ["hardening"],
                        "case": {"N": 11}, "t_max_periods": 150.0},
     {"Theta_sweep_status": "i_Theta", "disorder_sweep_status": "i_disorder"}),
    ("nonlinear-coupling", {"C_nl1": [0.0, 0.02], "n_Theta": 3, "regimes": ["softening"], "case": {"N": 11},
                            "t_max_periods": 150.0}, {"status": "i_Theta"}),
])
def test_line_panels_leave_out_the_runs_without_a_steady_state(study, cfg, status_vars, tmp_path, monkeypatch):
    """An end state that did not meet the criterion is not a result: the line panels (Figs. 5 and
    14 of the paper) drew it as a marker on the curve, with a grey band behind it."""
    from duffing_lattice.execution import run_study
    from duffing_lattice.store import open_zarr
    from duffing_lattice.status import Status

    ds = open_zarr(run_study(study, cfg, out=tmp_path / "s").path)
    # every run converged but the middle point of every curve (short runs: set, not computed)
    for name, dim in status_vars.items():
        var = ds[name]
        st = np.full(var.shape, int(Status.CONVERGED), dtype=var.dtype)
        np.moveaxis(st, var.dims.index(dim), -1)[..., 1] = int(Status.NOT_CONVERGED)
        ds[name] = var.copy(data=st)
    lines = []
    monkeypatch.setattr(plots, "save", lambda fig, out, stem, d=None: lines.extend(
        ln for ax in fig.axes for ln in ax.get_lines() if np.size(ln.get_xdata()) == 3) or [])
    getattr(plots, study.replace("-", "_"))(ds, tmp_path / "f")
    assert lines, "no line panel drawn"
    for ln in lines:
        y = np.asarray(ln.get_ydata(), dtype=float)
        assert np.isnan(y[1]) and np.all(np.isfinite(y[[0, 2]])), y
