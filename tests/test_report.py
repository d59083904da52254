"""The report stands alone: quick banner, HTML tables, embedded figures, statuses as words,
unconverged cases flagged; and a real headless browser renders it (every image loads, no console
error, a 1280 px screenshot that is not blank; where none is installed, every embedded image
decodes and is labelled)."""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from matplotlib.image import imread

from duffing_lattice import plots, report
from duffing_lattice.status import Status

CHROMIUM = os.environ.get("DUFFING_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


def _figure(tmp_path: Path, quick: bool) -> list[Path]:
    fig, ax = plots.subplots(figsize=(plots.COLUMN_IN, 2.0))
    ax.plot(np.linspace(0, 1, 50), np.sin(np.linspace(0, 6, 50)))
    ds = xr.Dataset(attrs={"quick": 1 if quick else 0})
    return plots.save(fig, tmp_path, "one-dof", ds)


def _entries(tmp_path: Path, quick: bool = True) -> list[dict]:
    figs = _figure(tmp_path, quick)
    table = tmp_path / "validation-rmse.md"
    table.write_text("| regime | F (m/s^2) | RMSE_eps |\n|---|---|---|\n| softening | 1050 | n/a (no steady state) |\n")
    attrs = {"package_version": "9.9", "git_revision": "abc1234", "created_utc": "2026-12-15T00:00:00+00:00",
             "quick": 1 if quick else 0, "config": json.dumps({"n_Theta": 121, "F_softening": 400.0})}
    return [{"name": "one-dof", "title": "Isolated oscillator", "caption": "c", "figures": figs, "tables": [table],
             "wall_s": 1.0, "compute_s": 2.0, "statuses": {"converged": 3, "not_converged": 1}, "attrs": attrs}]


def test_quick_report_says_so_and_stands_alone(tmp_path):
    md_path, html_path = report.write_report(_entries(tmp_path), tmp_path)
    md, page = md_path.read_text(), html_path.read_text()
    assert "QUICK RUN" in md.split("\n## ")[0]                     # banner at the top of report.md
    assert page.index("class='banner'") < page.index("<nav>")       # and of report.html
    assert "<pre>" not in page and "<table>" in page
    assert "src='data:image/png;base64," in page and "one-dof.png" not in page.split("<body>")[1].split("alt=")[0]
    assert "alt='Fig. 4 of the paper" in page                        # captions cite the paper's numbers
    assert "not converged 1" in page and "{&quot;" not in page       # statuses as words, not JSON
    assert "abc1234" in page and "n_Theta" in page and "Run time 1.0 s" in page
    assert "href='#one-dof'" in page and "id='one-dof'" in page      # table of contents


def test_full_report_has_no_banner(tmp_path):
    md_path, html_path = report.write_report(_entries(tmp_path, quick=False), tmp_path)
    assert "QUICK RUN" not in md_path.read_text() and "class='banner'" not in html_path.read_text()


def test_markdown_tables_become_html_tables():
    h = report.markdown_tables_to_html("intro **bold**\n\n| a | b |\n|---|---|\n| 1 | 2 |\n| 3 | 4 |\n")
    assert h.count("<table>") == 1 and h.count("<tr>") == 3 and "<th>a</th>" in h and "<strong>bold</strong>" in h


def _validation_ds(lattice_status: int) -> xr.Dataset:
    st = np.array([[int(Status.CONVERGED), lattice_status]], np.int8)
    ok = np.full((1, 2), int(Status.CONVERGED), np.int8)
    return xr.Dataset({"lattice_status": (("regime", "F"), st), "order1_status": (("regime", "F"), ok),
                       "order2_status": (("regime", "F"), ok),
                       "rmse_eps": (("regime", "F"), np.array([[0.0051, 3.7601]])),
                       "rmse_eps2": (("regime", "F"), np.array([[0.0008, 3.2303]]))},
                      coords={"regime": ["softening"], "F": [350.0, 1050.0]}, attrs={"study": "validation"})


def test_rmse_table_withholds_unconverged_cases():
    md = report.rmse_markdown(_validation_ds(int(Status.NOT_CONVERGED)))
    assert "3.7601" not in md and "3.2303" not in md and "n/a (no steady state)" in md
    assert "0.0051" in md and "not converged" in md and "1 of 2 cases" in md
    assert "2 of 2 cases" in report.rmse_markdown(_validation_ds(int(Status.CONVERGED)))


def test_status_table_gives_the_converged_fraction(tmp_path):
    attrs = dict(Status.cf_attrs())
    ds = xr.Dataset({"sweep_status": (("i",), np.array([0, 0, 0, 3], np.int8), attrs)}, attrs={"study": "x"})
    md = report.status_markdown(ds)
    assert "| sweep_status | 3 | 4 | 75 | irregular 1 |" in md
    ds["branch_status"] = (("i",), np.array([6, 6, 1, 6], np.int8), attrs)   # completed counts as done
    assert "| branch_status | 3 | 4 | 75 | not converged 1 |" in report.status_markdown(ds)
    assert [p.name for p in report.write_tables(ds, tmp_path)] == ["x-status.md"]


def _robustness_ds(quick: bool) -> xr.Dataset:
    dims = ("rule", "terms", "regime", "delta")
    k = np.array([[[[8, 0]]]])
    return xr.Dataset({"acceptance_rate": (dims, k / 12), "accepted": (dims, k),
                       "acceptance_ci_low": (dims, np.array([[[[0.35, 0.0]]]])),
                       "acceptance_ci_high": (dims, np.array([[[[0.9, 0.26]]]])),
                       "converged_fraction": (("terms", "regime", "delta"), np.array([[[1.0, 0.5]]]))},
                      coords={"rule": ["literal"], "terms": ["derived"], "regime": ["hardening"], "delta": [0.01, 0.1],
                              "sample": np.arange(12)}, attrs={"quick": 1 if quick else 0})


def test_acceptance_table_of_a_quick_run_states_its_sample_count():
    md = report.acceptance_markdown(_robustness_ds(True))
    assert "QUICK RUN" in md and "12 samples per cell" in md
    assert "66.7 (8/12; 35.0-90.0; converged 100)" in md and "0.0 (0/12; 0.0-26.0; converged 50)" in md
    assert "QUICK RUN" not in report.acceptance_markdown(_robustness_ds(False))


@pytest.mark.parametrize("quick", [True, False])
def test_every_table_beside_a_quick_store_says_it_is_quick(tmp_path, quick):
    ds = _robustness_ds(quick)
    ds.attrs["study"] = "robustness"
    attrs = dict(Status.cf_attrs())
    ds["sample_status"] = (("sample",), np.array([0] * 11 + [3], np.int8), attrs)
    paths = report.write_tables(ds, tmp_path)
    assert {p.name for p in paths} == {"robustness-acceptance.csv", "robustness-acceptance.md", "robustness-status.md"}
    for p in paths:
        text = p.read_text()
        if p.suffix == ".md":
            # the banner once, at the top (the acceptance table's own, with its sample count)
            assert text.startswith("**QUICK RUN") is quick and text.count("QUICK RUN") == int(quick)
        else:
            rows = text.splitlines()
            assert rows[0].endswith(",quick") and len(rows) == 3
            assert all(r.endswith(",true" if quick else ",false") for r in rows[1:])
    if quick:
        assert "12 samples per cell" in (tmp_path / "robustness-acceptance.md").read_text().split("\n")[0]


def test_marked_table_keeps_quoted_csv_fields():
    text = 'name,setup\n"a, b",x\n'
    assert report.marked_table("t.csv", text, True) == 'name,setup,quick\n"a, b",x,true\n'
    assert report.marked_table("t.md", "| a |\n", False) == "| a |\n"
    assert report.marked_table("t.md", "| a |\n", True).startswith("**QUICK RUN (--quick): coarse grids.")


# --- the browser test ---------------------------------------------------------------------------------
class _Images(HTMLParser):
    """Each <img>'s alt text and, decoded from its data URI, the pixel width a browser would show."""

    def __init__(self) -> None:
        super().__init__()
        self.widths: list[int] = []
        self.alts: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag != "img":
            return
        a = dict(attrs)
        src = a.get("src") or ""
        head, _, data = src.partition(",")
        png = base64.b64decode(data) if head == "data:image/png;base64" else b""
        self.widths.append(int(imread(io.BytesIO(png), format="png").shape[1]) if png else 0)
        self.alts.append(a.get("alt") or "")


def _browser() -> object | None:
    """playwright's entry point where a Chromium is installed, else None.

    playwright is in the test extra (make test installs it): a missing package is a broken install
    and fails here. The browser is a system program that pip cannot install: .ci/run installs
    Debian's chromium and sets DUFFING_REQUIRE_BROWSER=1, so that there a missing browser fails."""
    from playwright.sync_api import sync_playwright

    if Path(CHROMIUM).exists() or shutil.which(CHROMIUM):
        return sync_playwright
    if os.environ.get("DUFFING_REQUIRE_BROWSER") == "1":
        pytest.fail(f"no Chromium at {CHROMIUM} (DUFFING_CHROMIUM), although DUFFING_REQUIRE_BROWSER=1 says "
                    "this machine has one")
    return None


def test_report_renders_in_a_headless_browser(tmp_path):
    """Every image of the page, moved away from its PNGs, loads and is labelled with its paper
    figure; in Chromium, with no console error and a screenshot that is not blank. Where no
    browser is installed the same two checks run on the page's own bytes (each embedded PNG
    decoded, each alt read), and the rendering checks are the ones left out."""
    sync_playwright = _browser()
    entries = _entries(tmp_path)
    _, html_path = report.write_report(entries, tmp_path)
    # The page must stand alone: moving it away from its PNGs changes nothing.
    alone = tmp_path / "alone"
    alone.mkdir()
    page_path = alone / "report.html"
    shutil.copy(html_path, page_path)
    if sync_playwright is None:
        images = _Images()
        images.feed(page_path.read_text())
        assert images.widths and all(w > 0 for w in images.widths), images.widths
        assert all(a.startswith("Fig. 4") for a in images.alts), images.alts
        return
    errors: list[str] = []
    with sync_playwright() as p:  # type: ignore[operator]
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_path.as_uri())
            page.wait_for_load_state("load")
            widths = page.eval_on_selector_all("img", "els => els.map(e => e.complete ? e.naturalWidth : 0)")
            alts = page.eval_on_selector_all("img", "els => els.map(e => e.alt)")
            shot = page.screenshot(full_page=True)
        finally:
            browser.close()
    assert widths and all(w > 0 for w in widths), widths
    assert all(a.startswith("Fig. 4") for a in alts), alts
    assert errors == []
    img = imread(io.BytesIO(shot), format="png")
    assert img.shape[1] == 1280 and float(np.var(img[..., :3])) > 1e-3     # not blank


@pytest.mark.parametrize("study, config, lattice, absent", [
    # the bifurcation study's own N (a quick run's 5): the caption said N = 41, the case's
    ("bifurcation", {"N": 5}, "N = 5, alpha = 3", "N = 41"),
    # the saturation map's grids of N and C_l1, shown as grids
    ("saturation", {"N": [5, 11], "C_l1": [0.01, 0.025]}, "N = [5, 11], alpha = 3, C_l(1) = [1, 2.5] % omega0^2",
     "N = 41"),
    # a study-level disorder (disorder-toggle), as before
    ("disorder-toggle", {"disorder": -0.03}, "disorder -0.03 omega0^2 at site 20 (centre)", "disorder -0.05"),
    # the case's own values when the study sets none of them
    ("robustness", {"case": {"N": 21}}, "N = 21, alpha = 3", "N = 41"),
    # omega0 given instead of f0: the caption showed the default f0 = 100 Hz
    ("robustness", {"case": {"omega0": 600.0}}, "omega0 = 600 rad/s", "f0 = 100 Hz"),
])
def test_a_caption_describes_the_chain_the_study_ran(study, config, lattice, absent):
    from duffing_lattice.studies.base import REGISTRY

    ds = xr.Dataset(attrs={"config": json.dumps(config)})
    text = REGISTRY[study].caption(ds)
    assert lattice in text and absent not in text.split("Study settings")[0], text


def test_a_finished_stores_pending_parts_are_counted_as_not_computed():
    """A quick bifurcation report said "Statuses: completed 4, pending 3": the three were the parts
    its configuration does not compute, in a finished store (every task done)."""
    ds = xr.Dataset({"switch_status": (("k",), np.array([int(Status.PENDING)] * 3 + [int(Status.COMPLETED)] * 4,
                                                        dtype=np.int8), {"flag_meanings": "x"})})
    assert report.status_counts(ds) == {"not_computed": 3, "completed": 4}       # "not computed" in the report
