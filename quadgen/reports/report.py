"""The experiment report: one Markdown and one self-contained HTML page from one in-memory document.

Sections: caveats, Table I (in-between motion, :mod:`quadgen.reports.table1`),
the AMP comparison (policies imitating mocap vs generated reference motion,
per gait and simulator, with generated - mocap), the figures, the data
manifest (:meth:`quadgen.data.dataset.GaitDataset.manifest`) and provenance
(git commit, config hash, profile, MLflow run ids).

The document is a list of blocks (heading, paragraph, bullet list, table,
figure) that two small renderers turn into Markdown and HTML, so both always
show the same tables and numbers (formatted once, by :func:`format_value`).
No Markdown library is needed. The HTML embeds the figures as base64 data,
so the page opens alone; the Markdown links the copies under ``figures/``.

Atomicity: everything (``report.md``, ``report.html``, ``report.json``, one
CSV per table, ``figures/``) is written into a temporary folder that replaces
``out_dir`` as a whole (:func:`quadgen.utils.io.atomic_dir`); a failed build
raises and leaves the previous report as it was. Inputs are checked (every
figure must exist, every comparison row must have its fields) before
anything is written. ``out_dir`` belongs to the report: an existing folder
that holds no ``report.md`` is refused rather than replaced.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from quadgen.reports.layout import Cell, GridTable, amp_grid, run_url, table1_grids
from quadgen.utils.io import atomic_dir
from quadgen.vocabulary import ARMS, CONTROL_ARMS

__all__ = [
    "ReportFigure",
    "ReportInputs",
    "ReportResult",
    "ReportSection",
    "ReportTable",
    "METRIC_DIRECTIONS",
    "build_report",
    "compare_arms",
    "format_value",
    "table1_rows",
    "amp_comparison_rows",
    "manifest_rows",
    "provenance_rows",
]

AMP_REQUIRED = ("gait", "simulator", "metric", "mocap", "generated")
#: Optional control arms of the AMP comparison (quadgen.data.controls), shown when a row has them.
#: (substring of a metric name, higher is better), first match wins; unknown metrics are not judged
METRIC_DIRECTIONS: tuple[tuple[str, bool], ...] = (
    ("survival", True), ("alive", True), ("similarity", True), ("reward", True), ("success", True),
    ("rmse", False), ("error", False), ("fall", False), ("energy", False), ("cost", False), ("torque", False),
    ("slip", False),
)


# ----------------------------------------------------------------------------- inputs and outputs
@dataclass(frozen=True)
class ReportFigure:
    path: Path
    caption: str

    @classmethod
    def of(cls, item: Any) -> "ReportFigure":
        if isinstance(item, ReportFigure):
            return item
        if isinstance(item, (tuple, list)) and len(item) == 2:
            return cls(Path(item[0]), str(item[1]))
        if isinstance(item, Mapping) and "path" in item:
            return cls(Path(item["path"]), str(item.get("caption", "")))
        raise TypeError(f"report figure: expected ReportFigure, (path, caption) or {{'path', 'caption'}}, got {item!r}")


@dataclass(frozen=True)
class ReportSection:
    """A table of its own: ``name`` (its CSV's stem), a heading, a paragraph saying how to read it, rows."""

    name: str
    heading: str
    intro: str
    rows: Sequence[Mapping[str, Any]]


@dataclass
class ReportInputs:
    """What the report shows.

    ``table1``: :func:`quadgen.reports.table1.build_table1` output, a pandas
    DataFrame or a list of row dicts. ``amp_comparison``: long rows with
    ``gait, simulator, metric, mocap, generated`` and optionally ``unit``,
    ``mocap_std``, ``generated_std``, ``higher_is_better`` (see
    :func:`compare_arms` to make them from one row list per arm), or a
    DataFrame of them. ``figures``: :class:`ReportFigure` or ``(path,
    caption)`` pairs. ``manifest``: a dataset manifest. ``provenance``: git
    commit, config hash, MLflow run ids per table (nested dicts are
    flattened). ``notes``: honest caveats, printed first.
    """

    profile: str
    table1: Any = None
    amp_comparison: Any = None
    figures: Sequence[Any] = ()
    manifest: Mapping[str, Any] | None = None
    provenance: Mapping[str, Any] = field(default_factory=dict)
    notes: Sequence[str] = ()
    title: str = "quadgen experiment report"
    #: The MLflow UI (``quadgen services up``'s server): run ids become links to ``<url>/#/runs/<id>``.
    mlflow_ui_url: str | None = None
    #: One entry per policy evaluation (``gait, arm, seed, simulator, mlflow_run_id``): the AMP table's run links.
    amp_evaluations: Sequence[Mapping[str, Any]] = ()
    #: More tables after the AMP comparison, each a :class:`ReportSection` (and ``<name>.csv``).
    sections: Sequence["ReportSection"] = ()
    #: False: no Table I section at all (a report of the AMP experiment alone).
    show_table1: bool = True


@dataclass(frozen=True)
class ReportTable:
    name: str
    columns: tuple[str, ...]
    rows: tuple[dict[str, Any], ...]


@dataclass(frozen=True)
class ReportResult:
    out_dir: Path
    markdown: Path
    html: Path
    json: Path
    tables: dict[str, list[dict[str, Any]]]  # table name -> rows, as the report prints them (unformatted)
    csv: dict[str, Path]  # table name -> CSV beside the report
    figures: dict[str, str]  # path relative to out_dir -> caption, in report order


# ----------------------------------------------------------------------------- formatting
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
    try:  # numpy scalars
        import numpy as np

        if isinstance(v, np.generic):
            return format_value(v.item())
    except ImportError:
        pass
    return str(v)


def _coerce(text: str) -> Any:
    """A CSV cell back to int / float / str ('' -> None)."""
    if text == "":
        return None
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def _records(obj: Any, what: str) -> list[dict[str, Any]]:
    """Row dicts from a DataFrame or an iterable of mappings."""
    try:
        import pandas as pd

        if isinstance(obj, pd.DataFrame):
            return [{str(k): (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
                    for r in obj.to_dict("records")]
    except ImportError:
        pass
    if isinstance(obj, Mapping) or isinstance(obj, (str, bytes)):
        raise TypeError(f"report: {what} must be a list of row dicts or a pandas DataFrame, got {type(obj).__name__}")
    rows = []
    for i, r in enumerate(obj):
        if not isinstance(r, Mapping):
            raise TypeError(f"report: {what} row {i} is a {type(r).__name__}, not a dict")
        rows.append(dict(r))
    return rows


def _columns(rows: Sequence[Mapping[str, Any]], first: Sequence[str] = ()) -> tuple[str, ...]:
    cols = list(first)
    for r in rows:
        cols += [k for k in r if k not in cols]
    return tuple(cols)


# ----------------------------------------------------------------------------- tables
#: the Table I columns the report shows (every method's mean, the references and verdicts)
TABLE1_REPORT_COLUMNS = ("block", "block_key", "gait", "lengths", "hold_mean", "lerp_mean", "rsmt_mean", "rsmt_std", "ours_mean",
                         "ours_std", "ground_truth", "ours_better", "ours_beats_lerp",
                         "paper_reference_not_measured_rsmt", "paper_reference_not_measured_ours")


def table1_rows(table1: Any) -> list[dict[str, Any]]:
    """Table I rows: the CSV rows of a :func:`build_table1` dict (numbers typed), or the given rows."""
    if isinstance(table1, Mapping) and "blocks" in table1:
        from quadgen.reports.table1 import table1_csv

        return [{k: _coerce(v) for k, v in r.items()} for r in csv.DictReader(io.StringIO(table1_csv(table1)))]
    return _records(table1, "table1")


def _direction(row: Mapping[str, Any]) -> bool | None:
    if row.get("higher_is_better") is not None:
        return bool(row["higher_is_better"])
    name = str(row["metric"]).lower()
    return next((hib for key, hib in METRIC_DIRECTIONS if key in name), None)


def _number(row: Mapping[str, Any], key: str, i: int) -> float | None:
    v = row.get(key)
    if v is None:
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ValueError(f"report: amp_comparison row {i} ({row.get('gait')}, {row.get('simulator')}, "
                         f"{row.get('metric')}): field {key!r} is {v!r}, not a number") from None


def amp_comparison_rows(rows: Any) -> list[dict[str, Any]]:
    """Checked comparison rows with ``generated_minus_mocap`` and ``better`` (which arm, by the metric's
    direction; "(within std)" when the difference is not larger than the sum of the stds given)."""
    out = []
    for i, r in enumerate(_records(rows, "amp_comparison")):
        missing = [k for k in AMP_REQUIRED if k not in r]
        if missing:
            raise ValueError(f"report: amp_comparison row {i} lacks fields {missing} (needs {AMP_REQUIRED}): {r}")
        mocap, gen = _number(r, "mocap", i), _number(r, "generated", i)
        ms, gs = _number(r, "mocap_std", i), _number(r, "generated_std", i)
        diff = None if mocap is None or gen is None else gen - mocap
        hib = _direction(r)
        if diff is None or hib is None or math.isnan(diff):
            better = "n/a"
        elif diff == 0:
            better = "tie"
        else:
            better = "generated" if (diff > 0) == hib else "mocap"
            if ms is not None and gs is not None and abs(diff) <= ms + gs:
                better += " (within std)"
        row = {"gait": r["gait"], "simulator": r["simulator"], "metric": r["metric"], "unit": r.get("unit"),
               "mocap": mocap, "mocap_std": ms, "generated": gen, "generated_std": gs}
        for arm in ("mocap", "generated"):
            if f"{arm}_seeds" in r:
                row[f"{arm}_seeds"] = r[f"{arm}_seeds"]
        for control in CONTROL_ARMS:  # the controls separate "more speeds" from "a better generator"
            if control in r:
                value = _number(r, control, i)
                row[control], row[f"{control}_std"] = value, _number(r, f"{control}_std", i)
                if f"{control}_seeds" in r:
                    row[f"{control}_seeds"] = r[f"{control}_seeds"]
                row[f"generated_minus_{control}"] = None if value is None or gen is None else gen - value
        row.update({
               "generated_minus_mocap": diff,
               "direction": None if hib is None else ("higher is better" if hib else "lower is better"),
               "better": better})
        arms = {a: row[a] for a in ARMS
                if row.get(a) is not None and not math.isnan(row[a])}
        if hib is not None and len(arms) > 2:  # with a control, which of all the arms did best
            row["best_arm"] = (max if hib else min)(arms, key=arms.get)
        out.append(row)
    return out


def compare_arms(mocap: Iterable[Mapping[str, Any]], generated: Iterable[Mapping[str, Any]],
                 metrics: Sequence[str] | None = None, keys: Sequence[str] = ("gait", "simulator"),
                 units: Mapping[str, str] | None = None) -> list[dict[str, Any]]:
    """Long comparison rows from one wide row list per arm (``{gait, simulator, metric_a: .., metric_b: ..}``).

    Every ``keys`` combination must be in both arms; ``metrics`` default to
    the numeric columns the two arms share. ``<metric>_std`` columns become
    the stds.
    """
    def index(rows, arm):
        out = {}
        for i, r in enumerate(rows):
            miss = [k for k in keys if k not in r]
            if miss:
                raise ValueError(f"compare_arms: {arm} row {i} lacks {miss}")
            out[tuple(r[k] for k in keys)] = r
        return out

    a, b = index(list(mocap), "mocap"), index(list(generated), "generated")
    only = sorted(set(a) ^ set(b), key=str)
    if only:
        raise ValueError(f"compare_arms: {list(keys)} combinations in one arm only: {only}")
    rows = []
    for key in a:  # the mocap arm's order
        ra, rb = a[key], b[key]
        names = metrics or [k for k in ra if k in rb and k not in keys and not k.endswith("_std")
                            and isinstance(ra[k], (int, float)) and not isinstance(ra[k], bool)]
        for m in names:
            if m not in ra or m not in rb:
                raise ValueError(f"compare_arms: metric {m!r} missing for {dict(zip(keys, key))} "
                                 f"in {'mocap' if m not in ra else 'generated'}")
            rows.append({**dict(zip(keys, key)), "metric": m, "unit": (units or {}).get(m), "mocap": ra[m],
                         "generated": rb[m], "mocap_std": ra.get(f"{m}_std"), "generated_std": rb.get(f"{m}_std")})
    return rows


def manifest_rows(manifest: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per gait and split: segments, frames, seconds, real and synthetic frames (a dataset manifest's ``gaits``)."""
    gaits = manifest.get("gaits")
    if not isinstance(gaits, Mapping):
        raise ValueError("report: the manifest has no 'gaits' mapping (expected GaitDataset.manifest())")
    rows = []
    for g, entry in gaits.items():
        for split in ("train", "test"):
            s = entry.get(split) if isinstance(entry, Mapping) else None
            if not isinstance(s, Mapping):
                raise ValueError(f"report: manifest gaits.{g} has no '{split}' entry")
            frames = s.get("frames")
            syn = (s.get("synthetic") or {}).get("frames")
            rows.append({"gait": g, "split": split, "segments": s.get("segments"), "frames": frames,
                         "seconds": s.get("seconds"), "real_frames": (s.get("real") or {}).get("frames"),
                         "synthetic_frames": syn,
                         "synthetic_share": (syn / frames) if frames and syn is not None else None})
    return rows


def _flatten(d: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            out += _flatten(v, name + ".")
        else:
            out.append((name, json.dumps(v) if isinstance(v, (list, tuple, Mapping)) else v))
    return out


def provenance_rows(provenance: Mapping[str, Any], profile: str) -> list[dict[str, Any]]:
    items = _flatten(provenance)
    if not any(k == "profile" for k, _ in items):
        items.insert(0, ("profile", profile))
    return [{"key": k, "value": v} for k, v in items]


# ----------------------------------------------------------------------------- document
def _document(inputs: ReportInputs, tables: dict[str, ReportTable], figures: list[tuple[str, str]],
              table1_meta: Mapping[str, Any] | None) -> list[tuple]:
    doc: list[tuple] = [("h", 1, inputs.title), ("p", f"Profile: {inputs.profile}.")]
    doc += [("h", 2, "Caveats")]
    doc += [("ul", list(inputs.notes))] if inputs.notes else [("p", "None recorded.")]

    if inputs.show_table1 or "table1" in tables:
        doc.append(("h", 2, "Table I: in-between motion (L2 norm of global positions)"))
    if "table1" in tables:
        if table1_meta:
            doc.append(("p", f"{table1_meta.get('title', 'Table I')}; {table1_meta.get('length_text', '')}; "
                             f"units: {table1_meta.get('units', '?')}. Lower is better."))
            if table1_meta.get("warnings"):
                doc.append(("p", "Protocol warnings:"))
                doc.append(("ul", list(table1_meta["warnings"])))
        if table1_meta and "blocks" in table1_meta:
            # The paper's layout; every number of every method and metric is in table1.csv.
            grids = table1_grids(table1_meta, inputs.mlflow_ui_url)
            doc.append(("grid", grids[0]))
            if len(grids) > 1:
                doc.append(("h", 3, "Plausibility and style (same windows; lower is better unless said)"))
                doc.append(("grid", grids[1]))
        else:
            doc.append(("table", tables["table1"]))
        if table1_meta and table1_meta.get("notes"):
            doc.append(("ul", list(table1_meta["notes"])))
    elif inputs.show_table1:
        doc.append(("p", "Not produced by this run."))

    doc.append(("h", 2, "AMP: policies imitating mocap vs generated reference motion"))
    if "amp_comparison" in tables:
        doc.append(("p", "Per gait, arm and simulator, the main locomotion metrics. The long table "
                         "(amp_comparison.csv) has every metric with 'generated_minus_mocap' (generated arm minus "
                         "mocap arm) and 'better', which follows each metric's direction and says '(within std)' "
                         "when the difference is not larger than the sum of the two standard deviations."))
        doc.append(("grid", amp_grid(tables["amp_comparison"].rows, inputs.amp_evaluations, inputs.mlflow_ui_url)))
    else:
        doc.append(("p", "Not produced by this run."))

    for section in inputs.sections:
        doc += [("h", 2, section.heading), ("p", section.intro), ("table", tables[section.name])]

    doc.append(("h", 2, "Figures"))
    if figures:
        doc += [("figure", rel, cap, i + 1) for i, (rel, cap) in enumerate(figures)]
    else:
        doc.append(("p", "No figures."))

    doc.append(("h", 2, "Data manifest"))
    if "manifest" in tables:
        m = inputs.manifest or {}
        facts = [f"{k}: {m[k]}" for k in ("robot", "fps", "content_hash") if k in m]
        tot = m.get("totals") or {}
        if tot:
            facts.append(f"total frames: {tot.get('frames')} (real {(tot.get('real') or {}).get('frames')}, "
                         f"synthetic {(tot.get('synthetic') or {}).get('frames')})")
        if facts:
            doc.append(("ul", facts))
        doc.append(("table", tables["manifest"]))
    else:
        doc.append(("p", "No dataset manifest given."))

    doc.append(("h", 2, "Provenance"))
    if inputs.mlflow_ui_url:
        doc.append(("p", f"Run ids link to the MLflow UI at {inputs.mlflow_ui_url} (`quadgen services up`)."))
    doc.append(("table", tables["provenance"]))
    return doc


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
    out = ["| " + " | ".join(g.columns) + " |", "|" + "|".join("---" for _ in g.columns) + "|"]
    for i, row in enumerate(g.rows):
        if i in g.sections:
            out.append("| " + " | ".join([f"**{g.sections[i]}**"] + [""] * (len(g.columns) - 1)) + " |")
        out.append("| " + " | ".join(_md_grid_cell(c) for c in row) + " |")
    out.append("")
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


def _render_markdown(doc: list[tuple], ui_url: str | None = None) -> str:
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
            out.append("| " + " | ".join(t.columns) + " |")
            out.append("|" + "|".join("---" for _ in t.columns) + "|")
            out += ["| " + " | ".join(_md_cell(r.get(c), ui_url) for c in t.columns) + " |" for r in t.rows]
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


def _render_html(doc: list[tuple], out_dir: Path, ui_url: str | None = None) -> str:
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


def _csv_text(t: ReportTable) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(t.columns)
    for r in t.rows:
        w.writerow(["" if r.get(c) is None else (repr(r[c]) if isinstance(r[c], float) else r[c]) for c in t.columns])
    return buf.getvalue()


# ----------------------------------------------------------------------------- build
def _figure_names(figures: list[ReportFigure]) -> list[str]:
    """File names under figures/ (the source name, numbered when two figures share one)."""
    seen: dict[str, int] = {}
    for f in figures:
        seen[f.path.name] = seen.get(f.path.name, 0) + 1
    return [f"figures/{i + 1:02d}_{f.path.name}" if seen[f.path.name] > 1 else f"figures/{f.path.name}"
            for i, f in enumerate(figures)]


def build_report(inputs: ReportInputs, out_dir: str | Path, extra_files: Mapping[str, Path] | None = None
                 ) -> ReportResult:
    """Write ``report.md``, ``report.html``, ``report.json``, ``<table>.csv`` and ``figures/`` into ``out_dir``
    (replaced as a whole, atomically); returns what was written. See the module docstring.

    ``extra_files``: name -> file copied into the report folder as well (e.g. Table I's ``.tex``); such
    files may already live in ``out_dir`` (a folder holding only them counts as the report's own).
    """
    out_dir = Path(out_dir)
    extra = {str(k): Path(v) for k, v in (extra_files or {}).items()}
    for name, src in extra.items():
        if "/" in name or not src.is_file():
            raise FileNotFoundError(f"build_report: extra file {name!r} not found at {src}")
    only_extras = out_dir.is_dir() and all(p.name in extra for p in out_dir.iterdir())
    if out_dir.exists() and not only_extras and (
            not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / "report.md").exists())):
        raise FileExistsError(f"build_report: {out_dir} exists and is not a previous report (no report.md); "
                              "refusing to replace it")
    figures = [ReportFigure.of(f) for f in inputs.figures]
    for i, f in enumerate(figures):
        if not f.path.is_file():
            raise FileNotFoundError(f"build_report: figure {i + 1} ({f.caption!r}) not found at {f.path}")
        if f.path.stat().st_size == 0:
            raise ValueError(f"build_report: figure {i + 1} ({f.caption!r}) at {f.path} is empty")

    tables: dict[str, ReportTable] = {}
    table1_meta = None
    if inputs.table1 is not None:
        rows = table1_rows(inputs.table1)
        if not rows:
            raise ValueError("build_report: table1 has no rows")
        if isinstance(inputs.table1, Mapping):
            table1_meta = inputs.table1
        cols = _columns(rows)
        shown = tuple(c for c in TABLE1_REPORT_COLUMNS if c in cols) or cols  # the full table is in table1.csv
        tables["table1"] = ReportTable("table1", shown, tuple({c: r.get(c) for c in shown} for r in rows))
    if inputs.amp_comparison is not None:
        rows = amp_comparison_rows(inputs.amp_comparison)
        if not rows:
            raise ValueError("build_report: amp_comparison has no rows")
        tables["amp_comparison"] = ReportTable("amp_comparison", _columns(rows), tuple(rows))
    reserved = {"table1", "amp_comparison", "manifest", "provenance"}
    for section in inputs.sections:
        if section.name in reserved or section.name in tables or not section.name.isidentifier():
            raise ValueError(f"build_report: section name {section.name!r} is taken or not a plain name")
        if not section.rows:
            raise ValueError(f"build_report: section {section.name!r} has no rows")
        tables[section.name] = ReportTable(section.name, _columns(section.rows), tuple(section.rows))
    if inputs.manifest is not None:
        rows = manifest_rows(inputs.manifest)
        tables["manifest"] = ReportTable("manifest", _columns(rows), tuple(rows))
    provenance = dict(inputs.provenance or {})
    if table1_meta and table1_meta.get("provenance"):  # what build_table1 was told (run ids of its inputs)
        provenance.setdefault("table1", table1_meta["provenance"])
    rows = provenance_rows(provenance, inputs.profile)
    tables["provenance"] = ReportTable("provenance", ("key", "value"), tuple(rows))

    names = _figure_names(figures)
    fig_list = [(rel, f.caption) for rel, f in zip(names, figures)]
    doc = _document(inputs, tables, fig_list, table1_meta)
    summary = {
        "format": "quadgen-report", "version": 1, "title": inputs.title, "profile": inputs.profile,
        "notes": list(inputs.notes), "figures": [{"path": rel, "caption": cap} for rel, cap in fig_list],
        "tables": {n: {"columns": list(t.columns), "rows": [dict(r) for r in t.rows]} for n, t in tables.items()},
    }
    with atomic_dir(out_dir, own_files=tuple(extra)) as tmp:
        for name, src in extra.items():
            shutil.copyfile(src, tmp / name)
        (tmp / "figures").mkdir()
        for f, rel in zip(figures, names):
            shutil.copyfile(f.path, tmp / rel)
        for t in tables.values():
            (tmp / f"{t.name}.csv").write_text(_csv_text(t), encoding="utf-8")
        (tmp / "report.md").write_text(_render_markdown(doc, inputs.mlflow_ui_url), encoding="utf-8")
        (tmp / "report.html").write_text(_render_html(doc, tmp, inputs.mlflow_ui_url), encoding="utf-8")
        (tmp / "report.json").write_text(json.dumps(_json_ready(summary), indent=2, allow_nan=False) + "\n",
                                         encoding="utf-8")
    return ReportResult(
        out_dir=out_dir, markdown=out_dir / "report.md", html=out_dir / "report.html", json=out_dir / "report.json",
        tables={n: [dict(r) for r in t.rows] for n, t in tables.items()},
        csv={n: out_dir / f"{n}.csv" for n in tables}, figures=dict(fig_list),
    )


def _json_ready(v: Any) -> Any:
    """Plain JSON values: NaN -> None (JSON has no NaN), numpy scalars -> Python, paths and others -> str."""
    if isinstance(v, Mapping):
        return {str(k): _json_ready(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_ready(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        try:
            v = v.item()
        except (TypeError, ValueError):
            pass
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)
