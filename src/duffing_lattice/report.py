"""Tables and the report (Markdown and HTML) built from stored study Datasets.

``report.html`` stands alone: one file with the figures embedded (base64 PNG data URIs, with alt
text), HTML tables, statuses as words, a table of contents, each study's parameters, provenance
(package version, git revision, configuration) and run time, captions citing the paper's figure
numbers (:data:`duffing_lattice.plots.PAPER_FIGURES`). A quick run says so in a banner at the top
of both files and beside every rate (its sample count), and so does every table written beside a
store (:func:`marked_table`: a banner atop the Markdown, a ``quick`` column in the CSV). Tables that
rest on steady states give the converged fraction; runs that did not meet the steady-state
criterion get no RMSE.

Every file is written through ``duffing_lattice.atomic`` (temporary name, rename, umask mode).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import re
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import xarray as xr

from .atomic import write_text as write_text_atomic
from .plots import PAPER_FIGURES, is_quick, paper_figure
from .status import Status

__all__ = ["acceptance_table", "acceptance_markdown", "rule_variants_markdown", "rmse_markdown", "status_markdown",
           "write_tables", "marked_table", "status_counts", "write_report", "markdown_tables_to_html",
           "quick_banner", "PAPER_FIGURES"]


def acceptance_table(ds: xr.Dataset, rule: str = "literal") -> list[dict[str, Any]]:
    """Rows of Table "tab:acceptance_rates": delta, regime, terms, rate and its 95 % interval."""
    rows = []
    for terms in ds.terms.values:
        for regime in ds.regime.values:
            for d in ds.delta.values:
                s = ds.sel(rule=rule, terms=terms, regime=regime, delta=d)
                rows.append({"terms": str(terms), "regime": str(regime), "delta_percent": float(100 * d),
                             "accepted": int(s.accepted), "samples": int(ds.sizes["sample"]),
                             "rate_percent": float(100 * s.acceptance_rate),
                             "ci95_low_percent": float(100 * s.acceptance_ci_low),
                             "ci95_high_percent": float(100 * s.acceptance_ci_high),
                             "converged_percent": float(100 * ds.converged_fraction.sel(terms=terms, regime=regime, delta=d))})
    return rows


#: How :func:`quick_banner` begins (a Markdown table that has its banner starts with it, in bold).
QUICK_RUN = "QUICK RUN (--quick)"


def quick_banner(n_samples: int | None = None) -> str:
    """The one sentence a quick run carries at the top of every report and table."""
    n = f", {n_samples} samples per cell" if n_samples else ""
    return (f"{QUICK_RUN}: coarse grids{n}. These numbers show that the pipeline works; "
            "they are not results. Run `duffing-lattice reproduce` (without --quick) for the paper's settings.")


def marked_table(name: str, text: str, quick: bool) -> str:
    """A table file as :func:`write_tables` writes it beside a store.

    A Markdown table of a quick run starts with :func:`quick_banner` in bold (unless it has it
    already, as :func:`acceptance_markdown`'s, with its sample count); a CSV table gets a last
    column ``quick``, true or false in every row of every run (one schema), so that no row copied
    out of a quick run's file passes for a result of the paper's settings.
    """
    if name.endswith(".csv"):
        rows = list(csv.reader(io.StringIO(text)))
        if not rows:
            return text
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([*rows[0], "quick"])
        w.writerows([*r, "true" if quick else "false"] for r in rows[1:])
        return buf.getvalue()
    if quick and not text.startswith(f"**{QUICK_RUN}"):
        return f"**{quick_banner()}**\n\n{text}"
    return text


def acceptance_markdown(ds: xr.Dataset, rule: str = "literal") -> str:
    """The paper's table layout: delta rows, hardening and softening columns (one block per terms).

    Every cell gives the rate, the accepted count out of the samples, the 95 % Clopper-Pearson
    interval and the fraction of samples that met the steady-state criterion."""
    lines = []
    n = int(ds.sizes["sample"])
    if is_quick(ds.attrs):
        lines += [f"**{quick_banner(n)}**", ""]
    for terms in ds.terms.values:
        lines.append(f"terms = {terms}, rule = {rule}, {n} samples per cell; cell: rate % (accepted/samples; "
                     "95 % Clopper-Pearson interval; converged %)")
        lines.append("")
        regs = [str(r) for r in ds.regime.values]
        lines.append("| delta (%) | " + " | ".join(f"{r.capitalize()} case (%)" for r in regs) + " |")
        lines.append("|---|" + "---|" * len(regs))
        for d in ds.delta.values:
            cells = []
            for r in regs:
                s = ds.sel(rule=rule, terms=terms, regime=r, delta=d)
                conv = 100 * float(ds.converged_fraction.sel(terms=terms, regime=r, delta=d))
                cells.append(f"{100 * float(s.acceptance_rate):.1f} ({int(s.accepted)}/{n}; "
                             f"{100 * float(s.acceptance_ci_low):.1f}-{100 * float(s.acceptance_ci_high):.1f}; "
                             f"converged {conv:.0f})")
            lines.append(f"| {100 * d:g} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def rule_variants_markdown(ds: xr.Dataset) -> str:
    """How the acceptance rates depend on the open choices of the classification."""
    n = int(ds.sizes["sample"])
    lines = [f"Rates in % of {n} samples per cell.", "",
             "| rule | terms | regime | " + " | ".join(f"delta {100 * d:g} %" for d in ds.delta.values) + " |",
             "|---|---|---|" + "---|" * ds.sizes["delta"]]
    for rule in ds.rule.values:
        for terms in ds.terms.values:
            for regime in ds.regime.values:
                v = ds.acceptance_rate.sel(rule=rule, terms=terms, regime=regime).values
                lines.append(f"| {rule} | {terms} | {regime} | " + " | ".join(f"{100 * x:.1f}" for x in v) + " |")
    return "\n".join(lines)


def _converged(status: Any) -> bool:
    return bool(np.all(np.asarray(status) == int(Status.CONVERGED)))


def _label(code: Any) -> str:
    try:
        return Status.parse(int(code)).label.replace("_", " ")
    except ValueError:
        return f"status {code}"


def rmse_markdown(ds: xr.Dataset) -> str:
    """RMSE of order 1 and order 2 against the lattice; a case whose lattice or amplitude run did
    not meet the steady-state criterion gets no RMSE (it is marked, not tabulated as a result)."""
    lines = ["| regime | F (m/s^2) | lattice | order 1 | order 2 | RMSE_eps | RMSE_eps2 |",
             "|---|---|---|---|---|---|---|"]
    n_ok = n = 0
    for r in ds.regime.values:
        for F in ds.F.values:
            s = ds.sel(regime=r, F=F)
            st = {m: int(s[f"{m}_status"]) for m in ("lattice", "order1", "order2")}
            cells = []
            for m, key in (("order1", "rmse_eps"), ("order2", "rmse_eps2")):
                good = st["lattice"] == int(Status.CONVERGED) and st[m] == int(Status.CONVERGED)
                cells.append(f"{float(s[key]):.4f}" if good else "n/a (no steady state)")
            n += 1
            n_ok += all(v == int(Status.CONVERGED) for v in st.values())
            lines.append(f"| {r} | {F:g} | " + " | ".join(_label(st[m]) for m in ("lattice", "order1", "order2"))
                         + " | " + " | ".join(cells) + " |")
    lines += ["", f"Converged (all three runs met the steady-state criterion): {n_ok} of {n} cases."]
    return "\n".join(lines)


def status_markdown(ds: xr.Dataset) -> str:
    """Per status variable: how many runs met the steady-state criterion (or, for runs with a
    fixed end such as a continuation branch or a fixed-window simulation, completed), and the
    other outcomes."""
    lines = ["| variable | converged or completed | total | fraction (%) | other outcomes |", "|---|---|---|---|---|"]
    good = (int(Status.CONVERGED), int(Status.COMPLETED))
    rows = 0
    for name, var in ds.data_vars.items():
        if not (str(name).endswith("status") and var.attrs.get("flag_meanings")):
            continue
        vals = np.asarray(var.values).ravel()
        vals = vals[vals != int(Status.PENDING)]
        if vals.size == 0:
            continue
        ok = np.isin(vals, good)
        k = int(np.sum(ok))
        u, c = np.unique(vals[~ok], return_counts=True)
        other = ", ".join(f"{_label(int(a))} {int(b)}" for a, b in zip(u, c, strict=True)) or "none"
        lines.append(f"| {name} | {k} | {vals.size} | {100 * k / vals.size:.0f} | {other} |")
        rows += 1
    return "\n".join(lines) if rows else ""


def write_tables(ds: xr.Dataset, out: Path) -> list[Path]:
    """Study-specific tables beside the store (CSV and Markdown), and for every study with status
    variables its converged fraction (``NAME-status.md``)."""
    out = Path(out)
    tables: dict[str, str] = {}
    name = str(ds.attrs.get("study", ""))
    if name == "robustness":
        rows = acceptance_table(ds)
        keys = list(rows[0])
        tables["robustness-acceptance.csv"] = (",".join(keys) + "\n"
                                               + "\n".join(",".join(str(r[k]) for k in keys) for r in rows) + "\n")
        tables["robustness-acceptance.md"] = (acceptance_markdown(ds) + "\nDependence on the classification options:\n\n"
                                              + rule_variants_markdown(ds) + "\n")
    if name == "robustness" and "reading_accepted" in ds:
        from .studies.robustness import readings_tables
        tables.update(readings_tables(ds))               # robustness-readings[.md|.csv][-paper]
    if name == "bifurcation":
        from .studies.bifurcation import tables as bifurcation_tables
        tables.update(bifurcation_tables(ds))
    if name == "validation" and "rmse_eps" in ds:
        tables["validation-rmse.md"] = rmse_markdown(ds) + "\n"
    st = status_markdown(ds)
    if st and name:
        tables[f"{name}-status.md"] = st + "\n"
    quick = is_quick(ds.attrs)
    return [write_text_atomic(out / fname, marked_table(fname, text, quick)) for fname, text in tables.items()]


def _status_label(code: int) -> str:
    try:
        return Status.parse(code).label
    except ValueError:
        return str(code)


#: How :func:`status_counts` names ``pending`` in a finished store: every task is done there, so
#: what is still pending is a part the configuration does not compute (a quick bifurcation run's
#: branch switching), not work in progress.
NOT_COMPUTED = "not_computed"


def status_counts(ds: xr.Dataset) -> dict[str, int]:
    """How many samples ended with each status, over every ``*status`` flag variable of a finished
    store (``pending`` counted as :data:`NOT_COMPUTED`)."""
    counts: dict[str, int] = {}
    for name, var in ds.data_vars.items():
        if str(name).endswith("status") and var.attrs.get("flag_meanings"):
            vals, n = np.unique(var.values, return_counts=True)
            for v, c in zip(vals, n, strict=True):
                key = NOT_COMPUTED if int(v) == int(Status.PENDING) else _status_label(int(v))
                counts[key] = counts.get(key, 0) + int(c)
    return counts


# --- Markdown to HTML (only what the tables use) -------------------------------------------------
def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", t)
    return re.sub(r"`(.+?)`", r"<code>\1</code>", t)


def markdown_tables_to_html(text: str) -> str:
    """Markdown with pipe tables as HTML: each table a ``<table>``, other lines paragraphs."""
    out: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        if line.startswith("|"):
            block = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                block.append(lines[i].strip())
                i += 1
            rows = [[c.strip() for c in r.strip("|").split("|")] for r in block
                    if not re.fullmatch(r"\|?(\s*:?-+:?\s*\|)+\s*", r)]
            if rows:
                head, body = rows[0], rows[1:]
                out.append("<table><thead><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr></thead><tbody>"
                           + "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in body)
                           + "</tbody></table>")
            continue
        if line:
            out.append(f"<p>{_inline(line)}</p>")
        i += 1
    return "\n".join(out)


# --- the report ------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1100px;margin:1.5em auto;padding:0 1em;
color:#1a1a1a;line-height:1.45}
h1{font-size:1.6em}h2{font-size:1.3em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
.banner{background:#fde8e8;border:2px solid #c00000;color:#8a0000;padding:.6em 1em;font-weight:600;border-radius:4px}
nav ol{columns:2}figure{margin:1.2em 0}figure img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.92em;color:#333;margin-top:.3em}
table{border-collapse:collapse;margin:.6em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.25em .55em;
text-align:left;vertical-align:top}th{background:#f2f2f2}
.meta{font-size:.85em;color:#444}details{margin:.5em 0}pre{white-space:pre-wrap;font-size:.82em;background:#f7f7f7;
padding:.5em}
.status-bad{color:#a00000;font-weight:600}
"""


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9-]+", "-", name.lower()).strip("-") or "study"


def _statuses_text(statuses: Mapping[str, int]) -> str:
    if not statuses:
        return "no status variables"
    parts = [f"{k.replace('_', ' ')} {v}" for k, v in sorted(statuses.items(), key=lambda kv: -kv[1])]
    return ", ".join(parts)


def _figure_caption(path: Path) -> str:
    pf = paper_figure(path.stem)
    if pf is None:
        head = f"{path.stem}: beyond the paper."
    else:
        head = f"{pf.number} of the paper (\u201c{pf.label}\u201d): {pf.summary}."
    return head


def _config_rows(config: str) -> list[tuple[str, str]]:
    try:
        cfg = json.loads(config) if config else {}
    except ValueError:
        return [("config", config)]
    if not isinstance(cfg, dict):
        return [("config", str(cfg))]
    rows = []
    for k in sorted(cfg):
        v = cfg[k]
        rows.append((k, json.dumps(v) if isinstance(v, (dict, list)) else str(v)))
    return rows


def _png_data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def write_report(entries: list[dict[str, Any]], out: Path, title: str = "duffing-lattice: reproduction of the paper") -> list[Path]:
    """``report.md`` and ``report.html`` (self-contained): per study its figures with captions
    citing the paper's figure numbers, tables, run time, statuses as words, parameters and
    provenance. ``entries``: dicts with name, title, caption, figures (paths), tables (paths),
    wall_s, compute_s, statuses, attrs (the stored Dataset's attributes)."""
    out = Path(out)
    quick = any(is_quick(e.get("attrs", {})) for e in entries)
    md = [f"# {title}", ""]
    body = [f"<h1>{html.escape(title)}</h1>"]
    if quick:
        md += [f"> **{quick_banner()}**", ""]
        body.append(f"<p class='banner' role='alert'>{_inline(quick_banner())}</p>")
    # Table of contents, and the paper's figures against the study figures.
    md += ["## Contents", ""]
    toc = []
    for e in entries:
        md.append(f"- [{e['name']}: {e['title']}](#{_slug(e['name'])})")
        toc.append(f"<li><a href='#{_slug(e['name'])}'>{html.escape(e['name'])}</a>: {html.escape(e['title'])}</li>")
    md.append("")
    body.append("<nav><h2>Contents</h2><ol>" + "".join(toc) + "</ol></nav>")
    produced = {Path(f).stem for e in entries for f in e.get("figures", [])}
    fig_rows = [("| paper | label | study figure | shows |"), "|---|---|---|---|"]
    for stem, pf in PAPER_FIGURES.items():
        have = stem in produced
        fig_rows.append(f"| {pf.number} | {pf.label} | {stem if have else '(not in this run)'} | {pf.summary} |")
    md += ["## The paper's figures in this report", "", *fig_rows, ""]
    body.append("<h2>The paper's figures in this report</h2>" + markdown_tables_to_html("\n".join(fig_rows)))
    for e in entries:
        attrs = e.get("attrs", {})
        slug = _slug(e["name"])
        wall, comp = float(e.get("wall_s", 0.0)), float(e.get("compute_s", 0.0))
        timing = (f"Run time {wall:.1f} s wall clock; compute {comp:.1f} s summed over workers"
                  + (" (runs in parallel, so compute can exceed wall time)" if comp > wall else "") + ".")
        statuses = _statuses_text(e.get("statuses", {}))
        study_q = " (quick run)" if is_quick(attrs) else ""
        md += [f"## {e['name']}: {e['title']}{study_q}", "", f"<a id='{slug}'></a>", "", e.get("caption", ""), "",
               timing + f" Statuses: {statuses}.", ""]
        body += [f"<section id='{slug}'><h2>{html.escape(e['name'])}: {html.escape(e['title'])}{study_q}</h2>",
                 f"<p>{html.escape(e.get('caption', ''))}</p>",
                 f"<p class='meta'>{html.escape(timing)} Statuses: {html.escape(statuses)}.</p>"]
        for f in e.get("figures", []):
            p = Path(f)
            if p.suffix != ".png":
                continue
            cap = _figure_caption(p)
            if is_quick(attrs):
                cap += " Quick run: coarse grids."
            rel = p.relative_to(out) if p.is_relative_to(out) else p
            md += [f"![{cap}]({rel})", "", f"*{cap}* (PDF: {rel.with_suffix('.pdf')})", ""]
            if p.exists():
                body.append(f"<figure><img src='{_png_data_uri(p)}' alt='{html.escape(cap, quote=True)}'>"
                            f"<figcaption>{html.escape(cap)}</figcaption></figure>")
            else:
                body.append(f"<p class='status-bad'>missing figure {html.escape(str(rel))}</p>")
        for t in e.get("tables", []):
            if str(t).endswith(".md"):
                text = Path(t).read_text()
                md += [f"**{Path(t).stem}**", "", text, ""]
                body.append(f"<h3>{html.escape(Path(t).stem)}</h3>" + markdown_tables_to_html(text))
        prov = [(k, str(attrs.get(k))) for k in ("package_version", "git_revision", "created_utc", "config_hash")
                if k in attrs]
        prov.append(("quick", "yes" if is_quick(attrs) else "no"))
        cfg_rows = _config_rows(str(attrs.get("config", "")))
        md += ["Provenance: " + "; ".join(f"{k} = {v}" for k, v in prov), "",
               "Parameters: " + "; ".join(f"{k} = {v}" for k, v in cfg_rows), ""]
        prov_t = "\n".join(["| provenance | value |", "|---|---|"] + [f"| {k} | {v} |" for k, v in prov])
        cfg_t = "\n".join(["| parameter | value |", "|---|---|"] + [f"| {k} | {v.replace('|', '/')} |" for k, v in cfg_rows])
        body.append("<details><summary>Parameters and provenance</summary>" + markdown_tables_to_html(prov_t)
                    + markdown_tables_to_html(cfg_t) + "</details></section>")
    p1 = write_text_atomic(out / "report.md", "\n".join(md))
    p2 = write_text_atomic(out / "report.html", "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
                           "<meta name='viewport' content='width=device-width, initial-scale=1'><title>"
                           + html.escape(title) + "</title><style>" + _CSS + "</style></head><body>"
                           + "\n".join(body) + "</body></html>")
    return [p1, p2]
