"""plots and report: no import side effects, one registry without silent gaps, atomic umask writes."""

from __future__ import annotations

import os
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
