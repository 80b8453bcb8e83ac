"""The report's tables in the paper's layout, beside the long CSVs that hold every number.

* Table I (the paper's Table I: L2 norm of global positions, last frame and
  whole clip): methods as rows, gaits as columns, one block per metric, so
  it fits a page. Beside the learned methods (RSMT, ours) are the trivial
  baselines (hold last frame, linear interpolation), each with its number
  of seeds and spread (mean ± sample std), the test windows per gait and
  length, the paper's numbers as a labelled reference, and the MLflow runs
  of every number as links.
* The same layout for the plausibility and style metrics.
* The AMP comparison as gait x arm x simulator rows with the main
  locomotion metrics as columns; the best arm of each (gait, simulator,
  metric) in bold; the evaluation runs as links.

The long forms (``table1.csv``, ``amp_comparison.csv``, ``report.json``) are
unchanged: this module only chooses what a reader sees first.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from quadgen.metrics.spec import LOCOMOTION_SPECS, METRIC_SPECS
from quadgen.reports.table1 import METHOD_LABELS, METHODS, PAPER_LABEL, TABLE_GAITS
from quadgen.vocabulary import ARMS

#: A 32-hex-digit MLflow run id.
RUN_ID = re.compile(r"^[0-9a-f]{32}$")

#: The AMP table's columns: (metric of the AMP comparison, heading: its label in quadgen.metrics.spec).
AMP_MAIN_METRICS = tuple((m, LOCOMOTION_SPECS[m].label) for m in (
    "track_rmse_vx", "track_rmse_yaw_rate", "survival_time_s", "fall_rate", "claims_push_threshold",
    "footfall_similarity"))

@dataclass(frozen=True)
class Cell:
    """One cell of a :class:`GridTable`: text, optionally a link, bold (the best value) or italic (a reference)."""

    text: str
    href: str | None = None
    bold: bool = False
    italic: bool = False
    #: More links after the text (several seeds' runs in one cell): (text, href) pairs.
    links: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class GridTable:
    """A table laid out for reading, rendered with a link to the long CSV ``csv`` it summarises.

    ``sections``: row index -> a heading row spanning the table, printed before that row.
    """

    name: str
    columns: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]
    csv: str | None = None
    sections: Mapping[int, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()


def run_url(ui_url: str | None, run_id: Any) -> str | None:
    """The MLflow UI page of a run (``<ui>/#/runs/<id>``, which finds its experiment), or None."""
    if not ui_url or not isinstance(run_id, str) or not RUN_ID.match(run_id):
        return None
    return f"{ui_url.rstrip('/')}/#/runs/{run_id}"


def _runs_cell(run_ids: Sequence[str], ui_url: str | None, labels: Sequence[str] | None = None) -> Cell:
    ids = [r for r in run_ids if isinstance(r, str) and r]
    if not ids:
        return Cell("–")
    labels = list(labels) if labels else [r[:8] for r in ids]
    if not ui_url:
        return Cell(", ".join(r[:8] for r in ids))
    return Cell("", links=tuple((lab, run_url(ui_url, r) or "") for lab, r in zip(labels, ids)))


def num_text(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if v != 0 and abs(v) < 10 ** -digits:
        return f"{v:.1e}"
    return f"{v:.{digits}f}"


def pm_text(stats: Mapping[str, Any]) -> str:
    if stats.get("mean") is None:
        return "–"
    if stats.get("std") is None:
        return num_text(stats["mean"])
    return f"{num_text(stats['mean'])} ± {num_text(stats['std'])}"


# ----------------------------------------------------------------------------- Table I
def _method_runs(table: Mapping[str, Any]) -> dict[str, list[str]]:
    prov = table.get("provenance") or {}
    runs = {m: list(prov.get(f"mlflow_evaluation_runs_{m}") or []) for m in METHODS}
    if prov.get("mlflow_evaluation_run_ground_truth"):
        runs["ground_truth"] = [prov["mlflow_evaluation_run_ground_truth"]]
    return runs


def _seeds_text(n: int) -> str:
    return "–" if n == 0 else str(n)


#: Table I's verdict words (quadgen.reports.table1._pair) in a few characters, explained under the table
_SHORT_VERDICTS = (("by construction (not counted)", "c"), (" (point estimate, no interval)", "¹"),
                   (" (1 seed: data interval only)", "²"), ("within interval", "†"), ("better", "yes"),
                   ("worse", "no"))


def _short_verdict(text: str) -> str:
    """Table I's "ours vs ..." verdict in a few characters (the marks are explained under the table)."""
    for long, short in _SHORT_VERDICTS:
        text = text.replace(long, short)
    return text


def _block_grid(table: Mapping[str, Any], blocks: Sequence[Mapping[str, Any]], name: str, ui_url: str | None,
                with_paper: bool) -> GridTable:
    gaits = list(table["gaits"])
    methods = [m for m in METHODS if m in table["methods"]]
    runs = _method_runs(table)
    rows: list[tuple[Cell, ...]] = []
    sections: dict[int, str] = {}
    for b in blocks:
        sections[len(rows)] = b["label"]
        c = b["cells"]
        # a value set by construction (the target itself) is no method's achievement: never the bold best
        means = {m: [None if c[g][m].get("by_construction") else c[g][m]["mean"] for g in gaits] for m in methods}
        spec = METRIC_SPECS.get(b.get("metric"))
        higher = spec is not None and spec.higher_is_better
        best = []
        for i, _ in enumerate(gaits):
            vals = [means[m][i] for m in methods if means[m][i] is not None]
            top = (max if higher else min)(vals) if vals else None
            # every method ties (all 0, say): nothing to point at
            best.append(None if top is None or all(abs(v - top) <= 1e-6 for v in vals) else top)
        for m in methods:
            n_seeds = max((c[g][m]["n_seeds"] for g in gaits), default=0)
            cells = [Cell(METHOD_LABELS[m]), Cell(_seeds_text(n_seeds))]
            for i, g in enumerate(gaits):
                v = means[m][i]
                text = "= target (c)" if c[g][m].get("by_construction") else pm_text(c[g][m])
                cells.append(Cell(text, bold=v is not None and best[i] is not None and abs(v - best[i]) <= 1e-6))
            cells.append(_runs_cell(runs.get(m, []), ui_url))
            rows.append(tuple(cells))
        gt = [c[g].get("ground_truth") for g in gaits]
        if any(v is not None for v in gt):
            rows.append((Cell(METHOD_LABELS["ground_truth"], italic=True), Cell("–"))
                        + tuple(Cell(num_text(v), italic=True) for v in gt)
                        + (_runs_cell(runs.get("ground_truth", []), ui_url),))
        ratio = [c[g].get("ratio_ours_over_rsmt") for g in gaits]
        rows.append((Cell("ours / RSMT"), Cell(""))
                    + tuple(Cell(f"{num_text(r, 2)} {_short_verdict(c[g]['ours_better'])}" if r is not None else "–")
                            for r, g in zip(ratio, gaits)) + (Cell(""),))
        if "lerp" in methods:
            rows.append((Cell("ours better than lerp?"), Cell(""))
                        + tuple(Cell(_short_verdict(str(c[g].get("ours_vs_lerp", "–")))) for g in gaits) + (Cell(""),))
        if with_paper and any(c[g].get("paper") for g in gaits):
            for m in ("rsmt", "ours"):
                rows.append((Cell(f"{METHOD_LABELS[m]}, paper", italic=True), Cell("–"))
                            + tuple(Cell(num_text((c[g].get("paper") or {}).get(m)), italic=True) for g in gaits)
                            + (Cell(""),))
    windows = table.get("windows") or {}
    notes = []
    if windows:
        lengths = sorted({int(n) for g in gaits for n in (windows.get(g) or {})})
        rows.append((Cell(f"test windows {'/'.join(str(n) for n in lengths)}"), Cell(""))
                    + tuple(Cell("/".join(str((windows.get(g) or {}).get(n, 0)) for n in lengths)) for g in gaits)
                    + (Cell(""),))
        notes.append("Test windows: per gait, for each transition length (frames).")
    notes.append("Mean ± sample std over seeds (one seed: no spread). Bold: the best method of the gait (lowest; "
                 "highest for style accuracy). 'ours / RSMT': ratio of the means and whether ours is better: "
                 "yes / no when every interval (over seeds, over takes) excludes 0, † within an interval, ¹ a point "
                 "estimate (no interval), ² one seed (the interval over data only). '= target (c)' and 'c': set by "
                 "construction (the method ends on the target), never a win; Table I's own files have every arm "
                 "and comparison.")
    if with_paper:
        notes.append(f"Italic 'paper' rows: {PAPER_LABEL}.")
    return GridTable(name=name, columns=("method", "seeds", *gaits, "MLflow runs"), rows=tuple(rows),
                     csv="table1", sections=sections, notes=tuple(notes))


def table1_grids(table: Mapping[str, Any], ui_url: str | None = None) -> list[GridTable]:
    """Table I (last frame, whole clip) and, when evaluated, the plausibility metrics, in the paper's layout."""
    grids = [_block_grid(table, table["blocks"], "table1_layout", ui_url, with_paper=True)]
    if table.get("plausibility"):
        grids.append(_block_grid(table, table["plausibility"], "plausibility_layout", ui_url, with_paper=False))
    return grids


# ----------------------------------------------------------------------------- AMP
def amp_grid(rows: Sequence[Mapping[str, Any]], evaluations: Sequence[Mapping[str, Any]] = (),
             ui_url: str | None = None) -> GridTable:
    """Gait x arm x simulator rows, main metrics as columns (mean ± std over seeds), best arm in bold."""
    by_key = {(r["gait"], r["simulator"], r["metric"]): r for r in rows}
    seen = list(dict.fromkeys(r["gait"] for r in rows))  # the paper's gait order, others after
    gaits = [g for g in TABLE_GAITS if g in seen] + [g for g in seen if g not in TABLE_GAITS]
    sims = list(dict.fromkeys(r["simulator"] for r in rows))
    arms = [a for a in ARMS if any(r.get(a) is not None for r in rows)]
    metrics = [(m, head) for m, head in AMP_MAIN_METRICS if any(k[2] == m for k in by_key)]
    if not metrics:  # rows of other metrics (not the evaluation stage's): show them all
        metrics = [(m, m) for m in dict.fromkeys(r["metric"] for r in rows)]
    runs: dict[tuple[str, str, str], list[tuple[int, str]]] = {}
    for e in evaluations:
        runs.setdefault((e["gait"], e["arm"], e["simulator"]), []).append((int(e["seed"]), e.get("mlflow_run_id")))
    out: list[tuple[Cell, ...]] = []
    sections: dict[int, str] = {}
    for gait in gaits:
        sections[len(out)] = gait
        for arm in arms:
            for sim in sims:
                seeds = max((int(by_key[(gait, sim, m)].get(f"{arm}_seeds") or 0)
                             for m, _ in metrics if (gait, sim, m) in by_key), default=0)
                cells = [Cell(arm), Cell(sim), Cell(str(seeds) if seeds else "–")]
                for m, _ in metrics:
                    r = by_key.get((gait, sim, m))
                    if r is None or r.get(arm) is None:
                        cells.append(Cell("–"))
                        continue
                    text = num_text(r[arm])
                    if r.get(f"{arm}_std") is not None:
                        text += f" ± {num_text(r[f'{arm}_std'])}"
                    cells.append(Cell(text, bold=_is_best(r, arm, arms)))
                found = sorted(runs.get((gait, arm, sim), []))
                cells.append(_runs_cell([rid for _, rid in found], ui_url, [f"s{s}" for s, _ in found]))
                out.append(tuple(cells))
    notes = ("Mean ± std over seeds (std when more than one seed); bold: the best mean of the gait, simulator and "
             "metric (survival, largest push survived and footfall similarity: higher is better; the others lower). "
             "A best mean is not a verdict: the verdicts come from intervals over seeds (the claims table).",)
    return GridTable(name="amp_layout", columns=("arm", "simulator", "seeds", *[h for _, h in metrics], "MLflow runs"),
                     rows=tuple(out), csv="amp_comparison", sections=sections, notes=notes)


def _is_best(row: Mapping[str, Any], arm: str, arms: Sequence[str]) -> bool:
    hib = row.get("higher_is_better")
    if hib is None:
        direction = row.get("direction")
        hib = None if direction is None else direction.startswith("higher")
    vals = {a: row.get(a) for a in arms if row.get(a) is not None and math.isfinite(float(row[a]))}
    if hib is None or len(vals) < 2 or arm not in vals:
        return False
    best = (max if hib else min)(vals.values())
    if all(abs(v - best) <= 1e-12 for v in vals.values()):
        return False  # every arm ties: nothing to point at
    return abs(vals[arm] - best) <= 1e-12
