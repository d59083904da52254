"""Tables and the report (Markdown and HTML) built from stored study Datasets.

Every file is written through ``duffing_lattice.atomic`` (temporary name, rename, umask mode).
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .atomic import write_text as write_text_atomic
from .status import Status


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


def acceptance_markdown(ds: xr.Dataset, rule: str = "literal") -> str:
    """The paper's table layout: delta rows, hardening and softening columns (one block per terms)."""
    lines = []
    n = int(ds.sizes["sample"])
    for terms in ds.terms.values:
        lines.append(f"terms = {terms}, rule = {rule}, {n} samples per cell; rate (95 % Clopper-Pearson interval)")
        lines.append("")
        regs = [str(r) for r in ds.regime.values]
        lines.append("| delta (%) | " + " | ".join(f"{r.capitalize()} case (%)" for r in regs) + " |")
        lines.append("|---|" + "---|" * len(regs))
        for d in ds.delta.values:
            cells = []
            for r in regs:
                s = ds.sel(rule=rule, terms=terms, regime=r, delta=d)
                cells.append(f"{100 * float(s.acceptance_rate):.1f} ({100 * float(s.acceptance_ci_low):.1f}-"
                             f"{100 * float(s.acceptance_ci_high):.1f})")
            lines.append(f"| {100 * d:g} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def rule_variants_markdown(ds: xr.Dataset) -> str:
    """How the acceptance rates depend on the open choices of the classification."""
    lines = ["| rule | terms | regime | " + " | ".join(f"delta {100 * d:g} %" for d in ds.delta.values) + " |",
             "|---|---|---|" + "---|" * ds.sizes["delta"]]
    for rule in ds.rule.values:
        for terms in ds.terms.values:
            for regime in ds.regime.values:
                v = ds.acceptance_rate.sel(rule=rule, terms=terms, regime=regime).values
                lines.append(f"| {rule} | {terms} | {regime} | " + " | ".join(f"{100 * x:.1f}" for x in v) + " |")
    return "\n".join(lines)


def write_tables(ds: xr.Dataset, out: Path) -> list[Path]:
    """Study-specific tables beside the store (CSV and Markdown)."""
    out = Path(out)
    paths = []
    if ds.attrs.get("study") == "robustness":
        rows = acceptance_table(ds)
        keys = list(rows[0])
        csv = ",".join(keys) + "\n" + "\n".join(",".join(str(r[k]) for k in keys) for r in rows) + "\n"
        paths.append(write_text_atomic(out / "robustness-acceptance.csv", csv))
        md = acceptance_markdown(ds) + "\nDependence on the classification options:\n\n" + rule_variants_markdown(ds) + "\n"
        paths.append(write_text_atomic(out / "robustness-acceptance.md", md))
    if ds.attrs.get("study") == "validation" and "rmse_eps" in ds:
        lines = ["| regime | F (m/s^2) | RMSE_eps | RMSE_eps2 |", "|---|---|---|---|"]
        for r in ds.regime.values:
            for F in ds.F.values:
                s = ds.sel(regime=r, F=F)
                lines.append(f"| {r} | {F:g} | {float(s.rmse_eps):.4f} | {float(s.rmse_eps2):.4f} |")
        paths.append(write_text_atomic(out / "validation-rmse.md", "\n".join(lines) + "\n"))
    return paths


def _status_label(code: int) -> str:
    try:
        return Status.parse(code).label
    except ValueError:
        return str(code)


def status_counts(ds: xr.Dataset) -> dict[str, int]:
    """How many samples ended with each status, over every ``*status`` flag variable."""
    counts: dict[str, int] = {}
    for name, var in ds.data_vars.items():
        if str(name).endswith("status") and var.attrs.get("flag_meanings"):
            vals, n = np.unique(var.values, return_counts=True)
            for v, c in zip(vals, n, strict=True):
                key = _status_label(int(v))
                counts[key] = counts.get(key, 0) + int(c)
    return counts


def write_report(entries: list[dict[str, Any]], out: Path, title: str = "duffing-lattice: reproduction of the paper") -> list[Path]:
    """``report.md`` and ``report.html``: per study its figures with captions, tables, run time,
    sample statuses and provenance. ``entries``: dicts with name, title, caption, figures (paths),
    tables (paths), wall_s, statuses, attrs."""
    out = Path(out)
    md = [f"# {title}", ""]
    body = [f"<h1>{html.escape(title)}</h1>"]
    for e in entries:
        md += [f"## {e['name']}: {e['title']}", "", e.get("caption", ""), "",
               f"Run time {e['wall_s']:.1f} s (compute {e.get('compute_s', 0.0):.1f} s); statuses: "
               + ", ".join(f"{k} {v}" for k, v in sorted(e.get("statuses", {}).items())), ""]
        body += [f"<h2>{html.escape(e['name'])}: {html.escape(e['title'])}</h2>",
                 f"<p>{html.escape(e.get('caption', ''))}</p>",
                 f"<p>Run time {e['wall_s']:.1f} s; statuses: {html.escape(json.dumps(e.get('statuses', {})))}</p>"]
        for f in e.get("figures", []):
            if str(f).endswith(".png"):
                rel = Path(f).relative_to(out) if Path(f).is_relative_to(out) else Path(f)
                md += [f"![{e['name']}]({rel})", ""]
                body.append(f'<figure><img src="{html.escape(str(rel))}" style="max-width:100%"></figure>')
        for t in e.get("tables", []):
            if str(t).endswith(".md"):
                text = Path(t).read_text()
                md += [text, ""]
                body.append(f"<pre>{html.escape(text)}</pre>")
        attrs = e.get("attrs", {})
        prov = {k: attrs.get(k) for k in ("package_version", "git_revision", "created_utc") if k in attrs}
        md += [f"Provenance: `{json.dumps(prov)}`; configuration: `{attrs.get('config', '')[:2000]}`", ""]
        body.append(f"<p><small>Provenance: {html.escape(json.dumps(prov))}<br>configuration: "
                    f"{html.escape(attrs.get('config', '')[:2000])}</small></p>")
    p1 = write_text_atomic(out / "report.md", "\n".join(md))
    p2 = write_text_atomic(out / "report.html", "<!doctype html><html><head><meta charset='utf-8'><title>"
                           + html.escape(title) + "</title></head><body>" + "\n".join(body) + "</body></html>")
    return [p1, p2]
