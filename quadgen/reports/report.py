"""The experiment report: one Markdown and one self-contained HTML page from one in-memory document.

Sections: caveats, Table I (in-between motion, :mod:`quadgen.reports.table1`),
the AMP comparison (policies imitating mocap vs generated reference motion,
per gait and simulator, with generated - mocap), the figures, the data
manifest (:meth:`quadgen.data.dataset.GaitDataset.manifest`) and provenance
(git commit, config hash, profile, MLflow run ids).

The document is a list of blocks (heading, paragraph, bullet list, table,
figure) that :mod:`quadgen.reports.render` turns into Markdown and HTML, so
both always show the same tables and numbers. The rooms: this module
assembles the document and writes the folder; :mod:`quadgen.reports.report_rows`
makes the flat tables (Table I rows, manifest, provenance);
:mod:`quadgen.reports.amp_comparison` the AMP comparison with its verdicts;
:mod:`quadgen.reports.render` prints them.

Atomicity: everything (``report.md``, ``report.html``, ``report.json``, one
CSV per table, ``figures/``) is written into a temporary folder that replaces
``out_dir`` as a whole (:func:`quadgen.utils.io.atomic_dir`); a failed build
raises and leaves the previous report as it was. Inputs are checked (every
figure must exist, every comparison row must have its fields) before
anything is written. ``out_dir`` belongs to the report: an existing folder
that holds no ``report.md`` is refused rather than replaced.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from quadgen.reports.amp_comparison import METRIC_DIRECTIONS, amp_comparison_rows, compare_arms
from quadgen.reports.layout import amp_grid, table1_grids
from quadgen.reports.render import ReportTable, csv_text, format_value, render_html, render_markdown
from quadgen.reports.report_rows import (TABLE1_REPORT_COLUMNS, columns, json_ready, manifest_rows,
                                         provenance_rows, table1_rows)
from quadgen.utils.io import atomic_dir

#: what callers import from here (the rows, verdicts and formatting live in the rooms imported above)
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
class ReportResult:
    out_dir: Path
    markdown: Path
    html: Path
    json: Path
    tables: dict[str, list[dict[str, Any]]]  # table name -> rows, as the report prints them (unformatted)
    csv: dict[str, Path]  # table name -> CSV beside the report
    figures: dict[str, str]  # path relative to out_dir -> caption, in report order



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
                         "mocap arm) and 'point_leader', the arm whose mean is ahead by the metric's direction ('(within std)' "
                         "when the difference is not larger than the sum of the two standard deviations). Neither "
                         "it nor the bold best mean is a verdict: the verdicts over seeds are in the AMP report's "
                         "claims table."))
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



# ----------------------------------------------------------------------------- build
def _figure_names(figures: list[ReportFigure]) -> list[str]:
    """File names under figures/ (the source name, numbered when two figures share one)."""
    seen: dict[str, int] = {}
    for f in figures:
        seen[f.path.name] = seen.get(f.path.name, 0) + 1
    return [f"figures/{i + 1:02d}_{f.path.name}" if seen[f.path.name] > 1 else f"figures/{f.path.name}"
            for i, f in enumerate(figures)]


def _checked_extras(out_dir: Path, extra_files: Mapping[str, Path] | None) -> dict[str, Path]:
    """The extra files by name; refuses a missing one, and an ``out_dir`` that is not a previous report."""
    extra = {str(k): Path(v) for k, v in (extra_files or {}).items()}
    for name, src in extra.items():
        if "/" in name or not src.is_file():
            raise FileNotFoundError(f"build_report: extra file {name!r} not found at {src}")
    only_extras = out_dir.is_dir() and all(p.name in extra for p in out_dir.iterdir())
    if out_dir.exists() and not only_extras and (
            not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / "report.md").exists())):
        raise FileExistsError(f"build_report: {out_dir} exists and is not a previous report (no report.md); "
                              "refusing to replace it")
    return extra


def _checked_figures(inputs: ReportInputs) -> list[ReportFigure]:
    figures = [ReportFigure.of(f) for f in inputs.figures]
    for i, f in enumerate(figures):
        if not f.path.is_file():
            raise FileNotFoundError(f"build_report: figure {i + 1} ({f.caption!r}) not found at {f.path}")
        if f.path.stat().st_size == 0:
            raise ValueError(f"build_report: figure {i + 1} ({f.caption!r}) at {f.path} is empty")
    return figures


def _tables(inputs: ReportInputs) -> tuple[dict[str, ReportTable], Mapping[str, Any] | None]:
    """Every flat table of the report by name (checked), and the Table I dict when one was given."""
    tables: dict[str, ReportTable] = {}
    table1_meta = None
    if inputs.table1 is not None:
        rows = table1_rows(inputs.table1)
        if not rows:
            raise ValueError("build_report: table1 has no rows")
        if isinstance(inputs.table1, Mapping):
            table1_meta = inputs.table1
        cols = columns(rows)
        shown = tuple(c for c in TABLE1_REPORT_COLUMNS if c in cols) or cols  # the full table is in table1.csv
        tables["table1"] = ReportTable("table1", shown, tuple({c: r.get(c) for c in shown} for r in rows))
    if inputs.amp_comparison is not None:
        rows = amp_comparison_rows(inputs.amp_comparison)
        if not rows:
            raise ValueError("build_report: amp_comparison has no rows")
        tables["amp_comparison"] = ReportTable("amp_comparison", columns(rows), tuple(rows))
    reserved = {"table1", "amp_comparison", "manifest", "provenance"}
    for section in inputs.sections:
        if section.name in reserved or section.name in tables or not section.name.isidentifier():
            raise ValueError(f"build_report: section name {section.name!r} is taken or not a plain name")
        if not section.rows:
            raise ValueError(f"build_report: section {section.name!r} has no rows")
        tables[section.name] = ReportTable(section.name, columns(section.rows), tuple(section.rows))
    if inputs.manifest is not None:
        rows = manifest_rows(inputs.manifest)
        tables["manifest"] = ReportTable("manifest", columns(rows), tuple(rows))
    provenance = dict(inputs.provenance or {})
    if table1_meta and table1_meta.get("provenance"):  # what build_table1 was told (run ids of its inputs)
        provenance.setdefault("table1", table1_meta["provenance"])
    rows = provenance_rows(provenance, inputs.profile)
    tables["provenance"] = ReportTable("provenance", ("key", "value"), tuple(rows))
    return tables, table1_meta


def build_report(inputs: ReportInputs, out_dir: str | Path, extra_files: Mapping[str, Path] | None = None
                 ) -> ReportResult:
    """Write ``report.md``, ``report.html``, ``report.json``, ``<table>.csv`` and ``figures/`` into ``out_dir``
    (replaced as a whole, atomically); returns what was written. See the module docstring.

    ``extra_files``: name -> file copied into the report folder as well (e.g. Table I's ``.tex``); such
    files may already live in ``out_dir`` (a folder holding only them counts as the report's own).
    """
    out_dir = Path(out_dir)
    extra = _checked_extras(out_dir, extra_files)
    figures = _checked_figures(inputs)
    tables, table1_meta = _tables(inputs)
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
            (tmp / f"{t.name}.csv").write_text(csv_text(t), encoding="utf-8")
        (tmp / "report.md").write_text(render_markdown(doc, inputs.mlflow_ui_url), encoding="utf-8")
        (tmp / "report.html").write_text(render_html(doc, tmp, inputs.mlflow_ui_url), encoding="utf-8")
        (tmp / "report.json").write_text(json.dumps(json_ready(summary), indent=2, allow_nan=False) + "\n",
                                         encoding="utf-8")
    return ReportResult(
        out_dir=out_dir, markdown=out_dir / "report.md", html=out_dir / "report.html", json=out_dir / "report.json",
        tables={n: [dict(r) for r in t.rows] for n, t in tables.items()},
        csv={n: out_dir / f"{n}.csv" for n in tables}, figures=dict(fig_list),
    )
