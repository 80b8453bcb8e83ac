"""Table I of the paper from in-between evaluation rows: RSMT vs ours, per gait, mean and std over seeds.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Table I: L2 norm of global positions on the test set, for the
last frame and the whole clip, columns gallop / tripod / trotting / pacing,
rows RSMT (retrained on the same data) and ours.

Input: the rows of :func:`quadgen.metrics.inbetween.evaluate_inbetween`, one
list per seed and method::

    build_table1({"rsmt": [rows_seed0, rows_seed1, ...], "ours": [...]}, provenance={...})

Metrics: ``l2_pos_last`` ("last frame") and ``l2_pos_mean`` ("whole clip"):
the mean over links of the Euclidean distance between generated and
ground-truth world FK link positions, in metres, at the last generated frame
/ averaged over the generated frames (not RSMT's normalised L2P; the paper
does not state its units). For one transition length (``length=n``) or, by
default, the plain mean over every length evaluated (each length weighted
equally; a length with no test window for a gait is left out of that
gait's mean and the lengths used are recorded per cell).

Per cell: mean and sample standard deviation (n - 1) over seeds, the ratio
``ours / RSMT`` of the means, and "ours better?" -- lower is better; the
answer says "within seed spread" when the difference of the means is not
larger than the sum of the two standard deviations, and "1 seed" when a
method has a single seed (no spread known). The paper's own numbers are put
beside, labelled :data:`PAPER_LABEL`; they are *not* measured here.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from quadgen.metrics.spec import METRIC_SPECS, PLAUSIBILITY_BLOCKS, TABLE1_BLOCKS
from quadgen.metrics.verdict import compare
from quadgen.utils.io import atomic_write_text
from quadgen.utils.markdown import pipe_table
from quadgen.vocabulary import GAITS, METHOD_REGISTRY, REQUIRED_METHODS, TABLE_METHODS

TABLE_GAITS = GAITS
#: every method a table may hold, in row order: the trivial baselines first (quadgen.baselines.interpolation)
METHODS = TABLE_METHODS
METHOD_LABELS = {name: method.label for name, method in METHOD_REGISTRY.items()}
#: (key, label, metric column of evaluate_inbetween): Table I's two blocks, then the plausibility blocks
#: (what the paper claims beyond L2: physically plausible, of the asked style), from quadgen.metrics.spec
BLOCKS = TABLE1_BLOCKS
PAPER_LABEL = "paper (reference, not measured here)"
#: differences of means up to this are ties: the networks run in float32, whose rounding of world
#: positions of a few metres is ~1e-7 m
TIE_TOLERANCE = 1e-6
#: the paper's Table I (REFERENCE.md section 1.3); units not stated by the paper.
PAPER_TABLE1: dict[str, dict[str, dict[str, float]]] = {
    "last_frame": {
        "rsmt": {"gallop": 0.727, "tripod": 0.471, "trotting": 0.444, "pacing": 0.437},
        "ours": {"gallop": 0.214, "tripod": 0.465, "trotting": 0.344, "pacing": 0.329},
    },
    "whole_clip": {
        "rsmt": {"gallop": 0.501, "tripod": 0.450, "trotting": 0.497, "pacing": 0.277},
        "ours": {"gallop": 0.186, "tripod": 0.058, "trotting": 0.135, "pacing": 0.054},
    },
}


# ----------------------------------------------------------------------------- statistics
def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    """Mean and sample standard deviation (n - 1); std None for fewer than 2 values, both None for none."""
    vals = [float(v) for v in values]
    if not vals:
        return None, None
    m = sum(vals) / len(vals)
    if len(vals) < 2:
        return m, None
    return m, math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1))


def _verdict(ours: dict[str, Any], rsmt: dict[str, Any], higher_is_better: bool = False) -> tuple[str, bool | None]:
    """("yes" / "no" / ... , ours better?) for a metric where lower is better unless ``higher_is_better``."""
    spread = (ours["std"] or 0.0) + (rsmt["std"] or 0.0)
    v = compare(ours["mean"], rsmt["mean"], higher_is_better, spread=spread)
    if not v.known:
        return "n/a", None
    if v.tie:
        return "no (tie)", False
    word = "yes" if v.better else "no"
    if ours["n_seeds"] < 2 or rsmt["n_seeds"] < 2:
        return f"{word} (1 seed)", v.better
    if v.within_spread:
        return f"{word} (within seed spread)", v.better
    return word, v.better


def _lerp_verdict(ours: float | None, lerp: float | None, higher_is_better: bool) -> tuple[bool | None, str]:
    """(ours better than lerp?, its word): a difference below :data:`TIE_TOLERANCE` is float32 rounding of
    positions, not a win."""
    v = compare(ours, lerp, higher_is_better, tie_tolerance=TIE_TOLERANCE)
    if not v.known:
        return None, "–"
    if v.tie:
        return None, "tie"
    return v.better, _yes_no(v.better)


# ----------------------------------------------------------------------------- building
def _seed_values(rows: list[dict[str, Any]], metric: str, gait: str, length: int | None) -> tuple[float | None, list[int]]:
    """One seed's value for (metric, gait): the row of ``length``, or the mean over every length with a value."""
    sel = [r for r in rows if r.get("gait") == gait and (length is None or int(r["length"]) == int(length))]
    good = [r for r in sel if _finite(r.get(metric)) and int(r.get("sequences", 1)) > 0]
    if not good:
        return None, []
    return sum(float(r[metric]) for r in good) / len(good), sorted(int(r["length"]) for r in good)


def _check_protocol(rows_by: Mapping[str, list[list[dict[str, Any]]]], length: int | None) -> list[str]:
    """Differences of protocol (context frames, test windows, lengths) between methods and seeds."""
    problems = []
    contexts = {(m, i): sorted({int(r["context_frames"]) for r in rows if "context_frames" in r})
                for m, seeds in rows_by.items() for i, rows in enumerate(seeds)}
    if len({tuple(v) for v in contexts.values()}) > 1:
        problems.append(f"context frames differ between runs: {contexts}")
    seqs: dict[tuple[str, int], set[int]] = {}
    lengths: dict[tuple[str, int], set[int]] = {}
    for m, seeds in rows_by.items():
        for i, rows in enumerate(seeds):
            seen = set()
            lengths[(m, i)] = {int(r["length"]) for r in rows}
            for r in rows:
                key = (r["gait"], int(r["length"]))
                if key in seen:
                    problems.append(f"{m} seed {i}: more than one row for gait {key[0]!r}, length {key[1]}")
                seen.add(key)
                if "sequences" in r:
                    seqs.setdefault(key, set()).add(int(r["sequences"]))
    for key, counts in sorted(seqs.items()):
        if len(counts) > 1:
            problems.append(f"gait {key[0]!r}, length {key[1]}: different numbers of test sequences between runs "
                            f"{sorted(counts)} (not the same test windows)")
    if length is None and len({tuple(sorted(v)) for v in lengths.values()}) > 1:
        per_run = {f"{m}[{i}]": sorted(v) for (m, i), v in lengths.items()}
        problems.append(f"the runs evaluated different transition lengths: {per_run}")
    if length is not None:
        for (m, i), v in lengths.items():
            if int(length) not in v:
                problems.append(f"{m} seed {i} has no row for transition length {length}")
    return problems


def _checked_rows(rows_by_method_and_seed: Mapping[str, list[list[dict[str, Any]]]]
                  ) -> dict[str, list[list[dict[str, Any]]]]:
    """The row lists of the methods given, in :data:`METHODS` order; a required method missing, an
    unknown one or a seed without rows raises ``ValueError``."""
    missing = [m for m in REQUIRED_METHODS if not rows_by_method_and_seed.get(m)]
    if missing:
        raise ValueError(f"build_table1: no evaluation rows for {missing} "
                         f"(need one row list per seed for each of {REQUIRED_METHODS})")
    unknown = sorted(set(rows_by_method_and_seed) - set(METHODS))
    if unknown:
        raise ValueError(f"build_table1: unknown methods {unknown}; expected some of {METHODS}")
    present = tuple(m for m in METHODS if rows_by_method_and_seed.get(m))
    rows_by = {m: [list(seed) for seed in rows_by_method_and_seed[m]] for m in present}
    for m in present:
        for i, rows in enumerate(rows_by[m]):
            if not rows:
                raise ValueError(f"build_table1: {m} seed {i} has no rows")
    return rows_by


def _cell(rows_by: Mapping[str, list[list[dict[str, Any]]]], key: str, metric: str, gait: str, length: int | None,
          ground_truth: list[dict[str, Any]] | None, paper_reference: bool) -> dict[str, Any]:
    """One cell of a block: every method's mean and std over seeds, the ratios, verdicts and paper values."""
    cell: dict[str, Any] = {}
    used: set[int] = set()
    for m, seeds in rows_by.items():
        values = []
        for rows in seeds:
            v, ls = _seed_values(rows, metric, gait, length)
            if v is not None:
                values.append(v)
                used.update(ls)
        mean, std = mean_std(values)
        cell[m] = {"mean": mean, "std": std, "n_seeds": len(values), "values": values}
    mo, mr = cell["ours"]["mean"], cell["rsmt"]["mean"]
    cell["ratio_ours_over_rsmt"] = mo / mr if mo is not None and mr not in (None, 0.0) else None
    higher_is_better = METRIC_SPECS[metric].higher_is_better
    cell["ours_better"], cell["ours_lower"] = _verdict(cell["ours"], cell["rsmt"], higher_is_better)
    if "lerp" in cell:
        ml = cell["lerp"]["mean"]
        cell["ratio_ours_over_lerp"] = mo / ml if mo is not None and ml not in (None, 0.0) else None
        cell["ours_beats_lerp"], cell["ours_vs_lerp"] = _lerp_verdict(mo, ml, higher_is_better)
    if ground_truth:
        gv, _ = _seed_values(ground_truth, metric, gait, length)
        cell["ground_truth"] = gv
    cell["lengths"] = sorted(used)
    if paper_reference and key in PAPER_TABLE1 and gait in PAPER_TABLE1[key]["rsmt"]:
        pr, po = PAPER_TABLE1[key]["rsmt"][gait], PAPER_TABLE1[key]["ours"][gait]
        cell["paper"] = {"rsmt": pr, "ours": po, "ratio_ours_over_rsmt": po / pr, "ours_better": po < pr}
        cell["agrees_with_paper"] = None if cell["ours_lower"] is None else cell["ours_lower"] == (po < pr)
    else:
        cell["paper"] = None
        cell["agrees_with_paper"] = None
    return cell


def build_table1(rows_by_method_and_seed: Mapping[str, list[list[dict[str, Any]]]], paper_reference: bool = True, *,
                 length: int | None = None, provenance: Mapping[str, Any] | None = None,
                 gaits: Sequence[str] = TABLE_GAITS, strict: bool = True,
                 ground_truth: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """Table I (see the module docstring) as a JSON-ready dict; NaN / missing values are None.

    ``rows_by_method_and_seed``: ``{"rsmt": [rows, ...], "ours": [rows, ...]}``,
    one ``evaluate_inbetween`` row list per seed; ``"lerp"`` and ``"hold"``
    (the trivial baselines, one row list: they have no seed) are optional
    rows. ``ground_truth``: the rows of the test windows themselves, printed
    as the reference of the plausibility metrics. ``length``: one transition
    length, or None for the mean over all lengths. ``provenance``: run ids,
    commits, data hashes... printed under the table. ``strict``: a protocol
    difference between runs (context frames, number of test windows,
    lengths) raises ``ValueError``; with ``strict=False`` it is listed in
    ``warnings`` and printed with the table.
    """
    rows_by = _checked_rows(rows_by_method_and_seed)
    present = tuple(rows_by)
    problems = _check_protocol(rows_by, length)
    if problems and strict:
        raise ValueError("build_table1: the runs do not share one protocol:\n  " + "\n  ".join(problems))

    all_rows = [r for m in present for seed in rows_by[m] for r in seed]
    lengths = sorted({int(r["length"]) for r in all_rows}) if length is None else [int(length)]
    contexts = sorted({int(r["context_frames"]) for r in all_rows if "context_frames" in r})
    blocks = []
    plausibility = []
    for key, label, metric in BLOCKS + PLAUSIBILITY_BLOCKS:
        cells = {g: _cell(rows_by, key, metric, g, length, ground_truth, paper_reference) for g in gaits}
        block = {"key": key, "label": label, "metric": metric, "cells": cells}
        if (key, label, metric) in BLOCKS:
            blocks.append(block)
        elif any(c[m]["mean"] is not None for c in cells.values() for m in present):
            plausibility.append(block)  # rows without the metric (older evaluations) add no block

    length_text = (f"{length} frames" if length is not None
                   else "mean over transition lengths " + ", ".join(str(n) for n in lengths) + " frames")
    notes = [
        "L2 norm of global positions: mean over links of the Euclidean distance between generated and ground-truth "
        "world link positions (forward kinematics), metres; 'last frame' at the target's time, 'whole clip' "
        "averaged over the generated frames. Lower is better.",
        "mean ± sample std (n-1) over seeds; ratio = mean(ours) / mean(RSMT); 'ours better?' is 'within seed "
        "spread' when |difference of means| <= std(ours) + std(RSMT).",
        "RSMT = RSMT (Song et al. 2023) retrained here on the same data with the same budget "
        "(quadgen.baselines.rsmt; docs/RSMT_DIFFERENCES.md).",
    ]
    if paper_reference:
        notes.append(f"'{PAPER_LABEL}': the numbers printed in the paper's Table I; its units and protocol details "
                     "are not stated, so they are not directly comparable with the values measured here.")
    return {
        "title": "Table I: L2 norm of global positions on the test set",
        "units": "m",
        "gaits": list(gaits),
        "length": length,
        "length_text": length_text,
        "lengths": lengths,
        "context_frames": contexts,
        "methods": {m: {"label": METHOD_LABELS[m], "seeds": len(rows_by[m])} for m in present},
        "blocks": blocks,
        "plausibility": plausibility,
        "windows": _window_counts(all_rows, gaits),
        "paper_reference": ({"label": PAPER_LABEL, "source": "the paper's Table I (REFERENCE.md section 1.3)",
                             "values": PAPER_TABLE1} if paper_reference else None),
        "provenance": dict(provenance or {}),
        "warnings": problems,
        "notes": notes,
    }


def _window_counts(rows: list[dict[str, Any]], gaits: Sequence[str]) -> dict[str, dict[int, int]]:
    """Test windows per gait and length (the same for every method: checked by the protocol)."""
    out: dict[str, dict[int, int]] = {g: {} for g in gaits}
    for r in rows:
        if r.get("gait") in out:
            out[r["gait"]][int(r["length"])] = int(r.get("sequences", 0))
    return out


# ----------------------------------------------------------------------------- formatting
def _num(v: float | None, digits: int = 3) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def _pm(stats: dict[str, Any]) -> str:
    if stats["mean"] is None:
        return "–"
    if stats["std"] is None:
        return f"{stats['mean']:.3f}"
    return f"{stats['mean']:.3f} ± {stats['std']:.3f}"


def _yes_no(v: bool | None) -> str:
    return "–" if v is None else ("yes" if v else "no")


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    return "\n".join(pipe_table(header, rows))


def _seed_text(table: dict[str, Any]) -> str:
    return ", ".join(f"{v['label']}: {v['seeds']} seed{'s' if v['seeds'] != 1 else ''}"
                     for v in table["methods"].values())


def _methods(table: dict[str, Any]) -> list[str]:
    return [m for m in METHODS if m in table["methods"]]


def _blocks(table: dict[str, Any], table1: bool) -> list[dict[str, Any]]:
    """Table I's two blocks, or the plausibility blocks."""
    return list(table["blocks"]) if table1 else list(table.get("plausibility", []))


def _block_rows(table: dict[str, Any], b: dict[str, Any], with_verdicts: bool) -> list[list[str]]:
    gaits, c = table["gaits"], b["cells"]
    rows = [[f"{b['label']}, {METHOD_LABELS[m]}"] + [_pm(c[g][m]) for g in gaits] for m in _methods(table)]
    if any(c[g].get("ground_truth") is not None for g in gaits):
        rows.append([f"{b['label']}, {METHOD_LABELS['ground_truth']}"]
                    + [_num(c[g].get("ground_truth")) for g in gaits])
    if with_verdicts:
        rows.append([f"{b['label']}, ours / RSMT"] + [_num(c[g]["ratio_ours_over_rsmt"]) for g in gaits])
        rows.append([f"{b['label']}, ours better than RSMT?"] + [c[g]["ours_better"] for g in gaits])
    if "lerp" in table["methods"]:
        rows.append([f"{b['label']}, ours better than lerp?"] + [c[g].get("ours_vs_lerp", "–") for g in gaits])
    return rows


def table1_markdown(table: dict[str, Any]) -> str:
    gaits = table["gaits"]
    measured, plausibility, paper_rows, agree_rows, partial = [], [], [], [], []
    for b in _blocks(table, True):
        c = b["cells"]
        measured += _block_rows(table, b, with_verdicts=True)
        for g in gaits:
            if c[g]["lengths"] != table["lengths"]:
                used = ", ".join(str(n) for n in c[g]["lengths"]) or "none"
                partial.append(f"{b['label']}, {g}: lengths {used} only (no test window of the others)")
        if table["paper_reference"]:
            for m in REQUIRED_METHODS:
                paper_rows.append([f"{b['label']}, {METHOD_LABELS[m]}"]
                                  + [_num(c[g]["paper"][m]) if c[g]["paper"] else "–" for g in gaits])
            agree_rows.append([f"{b['label']}"] + [_yes_no(c[g]["agrees_with_paper"]) for g in gaits])
    for b in _blocks(table, False):
        plausibility += _block_rows(table, b, with_verdicts=False)
    ctx = ", ".join(str(c) for c in table["context_frames"]) or "?"
    windows = table.get("windows") or {}
    out = [f"# {table['title']}", "",
           f"Metres; {table['length_text']}; {ctx} context frames; mean ± std over seeds ({_seed_text(table)}). "
           "Lower is better.", ""]
    if table["warnings"]:
        out += ["**Protocol warnings** (the runs are not strictly comparable):", ""]
        out += [f"- {w}" for w in table["warnings"]] + [""]
    out += ["## Measured here", "", _md_table([""] + gaits, measured), ""]
    if windows:
        out += ["Test windows per gait (length: windows): "
                + "; ".join(f"{g} " + ", ".join(f"{n}: {k}" for n, k in sorted(windows[g].items()))
                            for g in gaits if g in windows), ""]
    if partial:
        out += [f"- {p}" for p in partial] + [""]
    if plausibility:
        out += ["## Plausibility and style (same windows; lower is better unless said)", "",
                _md_table([""] + gaits, plausibility), ""]
    if table["paper_reference"]:
        out += [f"## {PAPER_LABEL}", "", _md_table([""] + gaits, paper_rows), "",
                "Does the measured direction (ours lower than RSMT or not) agree with the paper's?", "",
                _md_table([""] + gaits, agree_rows), ""]
    out += ["## Provenance", ""]
    out += [f"- **{k}**: {v}" for k, v in table["provenance"].items()] or ["- (none given)"]
    out += ["", "## Notes", ""] + [f"- {n}" for n in table["notes"]]
    return "\n".join(out) + "\n"


def table1_csv(table: dict[str, Any]) -> str:
    methods = _methods(table)
    cols = ["block", "block_key", "metric", "gait", "lengths"]
    for m in methods:
        cols += [f"{m}_mean", f"{m}_std", f"{m}_seeds"]
    cols += ["ground_truth", "ratio_ours_over_rsmt", "ours_better", "ratio_ours_over_lerp", "ours_beats_lerp"]
    if table["paper_reference"]:
        cols += ["paper_reference_not_measured_rsmt", "paper_reference_not_measured_ours",
                 "paper_reference_not_measured_ratio", "agrees_with_paper"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)

    def val(v):
        return "" if v is None else (repr(v) if isinstance(v, float) else v)

    for b in _blocks(table, True) + _blocks(table, False):
        for g in table["gaits"]:
            c = b["cells"][g]
            row = [b["label"], b["key"], b["metric"], g, " ".join(str(n) for n in c["lengths"])]
            for m in methods:
                row += [val(c[m]["mean"]), val(c[m]["std"]), c[m]["n_seeds"]]
            row += [val(c.get("ground_truth")), val(c["ratio_ours_over_rsmt"]), c["ours_better"],
                    val(c.get("ratio_ours_over_lerp")), c.get("ours_vs_lerp", "")]
            if table["paper_reference"]:
                p = c["paper"] or {}
                row += [val(p.get("rsmt")), val(p.get("ours")), val(p.get("ratio_ours_over_rsmt")),
                        _yes_no(c["agrees_with_paper"]) if c["paper"] else ""]
            w.writerow(row)
    return buf.getvalue()


_TEX_ESCAPES = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def tex_escape(text: Any) -> str:
    return "".join(_TEX_ESCAPES.get(ch, ch) for ch in str(text))


def table1_tex(table: dict[str, Any]) -> str:
    gaits = table["gaits"]
    ncol = len(gaits) + 1

    def tex_pm(stats):
        if stats["mean"] is None:
            return "--"
        if stats["std"] is None:
            return f"{stats['mean']:.3f}"
        return f"${stats['mean']:.3f} \\pm {stats['std']:.3f}$"

    lines = [r"\begin{table}[htbp]", r"\centering",
             r"\caption{" + tex_escape(table["title"]) + " (m; " + tex_escape(table["length_text"])
             + "; mean $\\pm$ std over seeds, " + tex_escape(_seed_text(table)) + r"). Lower is better.}",
             r"\label{tab:table1_measured}",
             r"\begin{tabular}{l|" + "c" * len(gaits) + "}", r"\hline",
             "gait & " + " & ".join(tex_escape(g) for g in gaits) + r" \\", r"\hline",
             r"\multicolumn{" + str(ncol) + r"}{l}{\textit{measured here}} \\", r"\hline"]
    for b in _blocks(table, True):
        c = b["cells"]
        for m in _methods(table):
            lines.append(f"{tex_escape(b['label'])}, {METHOD_LABELS[m]} & " + " & ".join(tex_pm(c[g][m]) for g in gaits)
                         + r" \\")
        lines.append(f"{tex_escape(b['label'])}, ours/RSMT & "
                     + " & ".join(_num(c[g]["ratio_ours_over_rsmt"]).replace("–", "--") for g in gaits) + r" \\")
        lines.append(f"{tex_escape(b['label'])}, ours better? & "
                     + " & ".join(tex_escape(c[g]["ours_better"]) for g in gaits) + r" \\")
        lines.append(r"\hline")
    if table["paper_reference"]:
        lines.append(r"\multicolumn{" + str(ncol) + r"}{l}{\textit{" + tex_escape(PAPER_LABEL) + r"}} \\")
        lines.append(r"\hline")
        for b in _blocks(table, True):
            c = b["cells"]
            for m in REQUIRED_METHODS:
                lines.append(f"{tex_escape(b['label'])}, {METHOD_LABELS[m]} & "
                             + " & ".join(_num(c[g]["paper"][m]) if c[g]["paper"] else "--" for g in gaits) + r" \\")
            lines.append(r"\hline")
    lines.append(r"\end{tabular}")
    extra = []
    if table["warnings"]:
        extra.append(r"\textbf{Protocol warnings:} " + tex_escape("; ".join(table["warnings"])))
    prov = "; ".join(f"{k}: {v}" for k, v in table["provenance"].items()) or "(none given)"
    extra.append(r"Provenance: " + tex_escape(prov))
    lines += [r"\par\smallskip\footnotesize " + e for e in extra]
    lines.append(r"\end{table}")
    return "\n".join(lines) + "\n"


def write_table1(table: dict[str, Any], out_dir: str | Path) -> dict[str, Path]:
    """Write ``table1.md``, ``table1.csv`` and ``table1.tex`` atomically; returns their paths by format."""
    out_dir = Path(out_dir)
    return {
        "md": atomic_write_text(out_dir / "table1.md", table1_markdown(table)),
        "csv": atomic_write_text(out_dir / "table1.csv", table1_csv(table)),
        "tex": atomic_write_text(out_dir / "table1.tex", table1_tex(table)),
    }
