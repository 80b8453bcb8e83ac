"""How the report's blocks are printed: Markdown and self-contained HTML, from one document.

A document is a list of blocks, each a tuple: ``("h", level, text)``,
``("p", text)``, ``("ul", items)``, ``("table", ReportTable)``, ``("grid",
GridTable)`` (:mod:`quadgen.reports.layout`), ``("figure", path relative to
the report, caption, number)``. :func:`render_markdown` and
:func:`render_html` turn it into the two pages, so both always show the same
tables and numbers, formatted once by :func:`format_value`. No Markdown
library is needed. The HTML embeds the figures as base64 data, so the page
opens alone; the Markdown links the copies under ``figures/``.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from quadgen.reports.layout import Cell, GridTable, run_url
from quadgen.utils.markdown import pipe_table

__all__ = ["ReportTable", "csv_text", "format_value", "render_html", "render_markdown"]


@dataclass(frozen=True)
class ReportTable:
    """A flat table of the report: its name (its CSV's stem), columns, rows."""

    name: str
    columns: tuple[str, ...]
    rows: tuple[dict[str, Any], ...]


def format_value(v: Any) -> str:
    """How every table cell is printed (Markdown, HTML): 4 significant digits, exponent outside [1e-3, 1e4)."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if v == 0.0:
            return "0"
        if abs(v) >= 1e4 or abs(v) < 1e-3:
            return f"{v:.3e}"
        return f"{v:.4g}"
    if isinstance(v, np.generic):  # numpy scalars
        return format_value(v.item())
    return str(v)



def _md_cell(v: Any, ui_url: str | None = None) -> str:
    text = format_value(v).replace("|", "\\|").replace("\n", " ")
    href = run_url(ui_url, v)
    return f"[{text}]({href})" if href else text


def _md_grid_cell(c: Cell) -> str:
    text = c.text.replace("|", "\\|").replace("\n", " ")
    if c.href:
        text = f"[{text}]({c.href})"
    if c.links:
        text = " ".join([text] * bool(text) + [f"[{t}]({h})" if h else t for t, h in c.links])
    if c.bold and text:
        text = f"**{text}**"
    if c.italic and text:
        text = f"*{text}*"
    return text


def _md_grid(g: GridTable) -> list[str]:
    rows: list[list[str]] = []
    for i, row in enumerate(g.rows):
        if i in g.sections:
            rows.append([f"**{g.sections[i]}**"] + [""] * (len(g.columns) - 1))
        rows.append([_md_grid_cell(c) for c in row])
    out = pipe_table(g.columns, rows) + [""]
    out += [f"- {n}" for n in g.notes]
    if g.csv:
        out.append(f"- Every number: [{g.csv}.csv]({g.csv}.csv).")
    return out + [""]


def _html_grid_cell(c: Cell) -> str:
    e = html.escape
    text = e(c.text)
    if c.href:
        text = f'<a href="{e(c.href)}">{text}</a>'
    if c.links:
        text = " ".join([text] * bool(text) + [f'<a href="{e(h)}">{e(t)}</a>' if h else e(t) for t, h in c.links])
    if c.bold:
        text = f"<b>{text}</b>"
    if c.italic:
        text = f"<i>{text}</i>"
    return f"<td>{text}</td>"


def _html_grid(g: GridTable) -> str:
    e = html.escape
    head = "".join(f"<th>{e(c)}</th>" for c in g.columns)
    body = []
    for i, row in enumerate(g.rows):
        if i in g.sections:
            body.append(f'<tr class="section"><th colspan="{len(g.columns)}">{e(g.sections[i])}</th></tr>')
        body.append("<tr>" + "".join(_html_grid_cell(c) for c in row) + "</tr>")
    notes = list(g.notes) + ([f"Every number: {g.csv}.csv."] if g.csv else [])
    foot = ("<ul>" + "".join(f"<li>{e(n)}</li>" for n in notes) + "</ul>") if notes else ""
    return (f'<table id="table-{e(g.name)}" class="grid"><thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(body)}</tbody></table>{foot}")


def render_markdown(doc: list[tuple], ui_url: str | None = None) -> str:
    out: list[str] = []
    for block in doc:
        kind = block[0]
        if kind == "h":
            out += ["#" * block[1] + " " + block[2], ""]
        elif kind == "p":
            out += [block[1], ""]
        elif kind == "ul":
            out += [f"- {str(item)}" for item in block[1]] + [""]
        elif kind == "table":
            t: ReportTable = block[1]
            out += pipe_table(t.columns, ([_md_cell(r.get(c), ui_url) for c in t.columns] for r in t.rows))
            out += ["", f"(CSV: [{t.name}.csv]({t.name}.csv))", ""]
        elif kind == "grid":
            out += _md_grid(block[1])
        elif kind == "figure":
            _, rel, cap, n = block
            out += [f"![Figure {n}: {cap}]({rel})", "", f"*Figure {n}: {cap}*", ""]
    return "\n".join(out).rstrip() + "\n"


_CSS = """body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}table{border-collapse:collapse;margin:0.8em 0;font-size:0.85em}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#f3f3f3}
td:first-child,th:first-child{text-align:left}figure{margin:1.2em 0}img{max-width:100%}
figcaption{font-style:italic;font-size:0.9em;color:#444}
table.grid td{white-space:nowrap}tr.section th{text-align:left;background:#e8eef6}"""


def _html_cell(v: Any, ui_url: str | None) -> str:
    text = html.escape(format_value(v))
    href = run_url(ui_url, v)
    return f'<td><a href="{html.escape(href)}">{text}</a></td>' if href else f"<td>{text}</td>"


def render_html(doc: list[tuple], out_dir: Path, ui_url: str | None = None) -> str:
    e = html.escape
    title = next((b[2] for b in doc if b[0] == "h" and b[1] == 1), "report")
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">', f"<title>{e(title)}</title>",
           f"<style>{_CSS}</style>", "</head>", "<body>"]
    for block in doc:
        kind = block[0]
        if kind == "h":
            out.append(f"<h{block[1]}>{e(block[2])}</h{block[1]}>")
        elif kind == "p":
            out.append(f"<p>{e(block[1])}</p>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{e(str(item))}</li>" for item in block[1]) + "</ul>")
        elif kind == "table":
            t: ReportTable = block[1]
            head = "".join(f"<th>{e(c)}</th>" for c in t.columns)
            body = "".join("<tr>" + "".join(_html_cell(r.get(c), ui_url) for c in t.columns) + "</tr>"
                           for r in t.rows)
            out.append(f'<table id="table-{e(t.name)}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>')
        elif kind == "grid":
            out.append(_html_grid(block[1]))
        elif kind == "figure":
            _, rel, cap, n = block
            data = base64.b64encode((out_dir / rel).read_bytes()).decode("ascii")
            mime = "image/svg+xml" if rel.lower().endswith(".svg") else f"image/{Path(rel).suffix.lstrip('.').lower()}"
            out.append(f'<figure><img src="data:{mime};base64,{data}" alt="Figure {n}: {e(cap)}" '
                       f'data-source="{e(rel)}"><figcaption>Figure {n}: {e(cap)}</figcaption></figure>')
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"



def csv_text(t: ReportTable) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(t.columns)
    for r in t.rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in t.columns])
    return buf.getvalue()

