"""Table I of the paper from in-between evaluation rows: RSMT vs ours and the fair arms, per gait, with intervals.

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

Rows: the trivial baselines (hold, lerp), RSMT, ours (the headline: the
generator as the profile trains it and ``quadgen generate --context`` runs it)
and the fair arms of issue 23 (:mod:`quadgen.reports.table1_arms`: RSMT with
ours' target correction, ours without it, ours through the first-frame phase
predictor), all on the same test windows.

Per cell and method: mean and sample standard deviation (n - 1) over seeds
and, beside it, a 95 % interval over the data: a two-stage bootstrap over the
test takes and the windows within them (:mod:`quadgen.metrics.take_bootstrap`).
A value a method has by construction (:data:`ENDPOINT_METRICS` of the lerp and
of every endpoint-corrected method) is printed :data:`BY_CONSTRUCTION` and is
never a ratio, a win or a paper agreement. Every block has the verdicts of
:data:`PAIRS` -- "better" / "worse" only when every interval of the
difference (Welch over seeds, the bootstrap over takes) excludes 0, "within
interval" otherwise -- and the table counts them (``tally``). The paper's own
numbers are put beside, labelled :data:`PAPER_LABEL`; they are *not* measured
here, and the measured direction is compared with theirs only where both
values are measured.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from quadgen.metrics.intervals import welch_difference
from quadgen.metrics.spec import INBETWEEN_METRICS, METRIC_SPECS, PLAUSIBILITY_BLOCKS, POOLED, TABLE1_BLOCKS
from quadgen.metrics.take_bootstrap import PER_WINDOW, percentile_interval, take_counts, take_weights, weighted_metric
from quadgen.metrics.verdict import compare
from quadgen.reports.table1_arms import endpoint_corrected_methods
from quadgen.utils.io import atomic_write_text
from quadgen.utils.markdown import pipe_table
from quadgen.vocabulary import GAITS, METHOD_REGISTRY, REQUIRED_METHODS, TABLE1_ARMS, TABLE_METHODS

TABLE_GAITS = GAITS
#: every method a table may hold, in row order: the trivial baselines first (quadgen.baselines.interpolation)
METHODS = TABLE_METHODS
METHOD_LABELS = {name: method.label for name, method in METHOD_REGISTRY.items()}
#: (key, label, metric column of evaluate_inbetween): Table I's two blocks, then the plausibility blocks
#: (what the paper claims beyond L2: physically plausible, of the asked style), from quadgen.metrics.spec
BLOCKS = TABLE1_BLOCKS
PAPER_LABEL = "paper (reference, not measured here)"
#: the comparisons of every cell (a, b): the headline and each fair arm against RSMT and the lerp, and ours
#: against RSMT with the same correction (a pair is shown when both methods are rows)
PAIRS: tuple[tuple[str, str], ...] = (
    ("ours", "rsmt"), ("ours", "lerp"), ("ours", "rsmt_corrected"), ("rsmt_corrected", "lerp"),
    ("ours_uncorrected", "rsmt"), ("ours_uncorrected", "lerp"), ("ours_predictor", "rsmt"), ("ours_predictor", "lerp"),
)
#: metrics an endpoint-corrected method (and the lerp) satisfies by construction: it ends on the target, so its
#: last frame and its target reach (the metrics quadgen.metrics.spec marks by construction for the lerp) and, up
#: to the path's curvature, its mean speed (the lerp's exactly) are the target's
ENDPOINT_METRICS: tuple[str, ...] = tuple(
    s.name for s in INBETWEEN_METRICS if "lerp" in s.by_construction) + ("velocity_error",)
#: how a value set by construction is printed (instead of its number)
BY_CONSTRUCTION = "= target by construction"
#: how a comparison with such a value is printed (it is never a win, a loss or agreement with the paper)
BY_CONSTRUCTION_VERDICT = "by construction (not counted)"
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


def is_by_construction(method: str, metric: str, endpoint_corrected: Sequence[str]) -> bool:
    """``method`` scores ``metric`` by how it is built: the lerp and every endpoint-corrected method end on
    the target (:data:`ENDPOINT_METRICS`)."""
    return metric in ENDPOINT_METRICS and (method == "lerp" or method in endpoint_corrected)


def _seed_interval(a: dict[str, Any], b: dict[str, Any], method_b: str) -> tuple[float, float] | None:
    """Welch's 95 % interval of mean(a) - mean(b) over seeds (:func:`quadgen.metrics.intervals.welch_difference`);
    a trivial baseline is deterministic (no seed spread), so its one value stands for every seed; None when a
    learned side has fewer than 2 seeds."""
    va, vb = list(a["values"]), list(b["values"])
    if METHOD_REGISTRY[method_b].kind == "trivial" and len(vb) == 1:
        vb = vb * 2  # a constant: Welch's interval becomes the one-sample t interval of a
    if len(va) < 2 or len(vb) < 2:
        return None
    d = welch_difference(va, vb)
    return (d.lo, d.hi) if d.tested else None


def _pair(cell: dict[str, Any], a: str, b: str, metric: str, draws: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The verdict of method ``a`` against ``b`` in one cell, from intervals, never from point estimates alone.

    ``outcome``: ``by construction`` (either side scores the metric by how it is built: not evidence, never
    counted), ``n/a`` (a value missing), ``tie`` (a difference within float32 rounding), ``better`` /
    ``worse`` (every interval available -- over seeds, and over data by the bootstrap over takes -- excludes
    0 on the same side), ``within interval`` (some interval holds 0), or ``better`` / ``worse`` with
    ``point_estimate`` true when no interval exists (1 seed and no per-window data: not counted).
    ``counted``: the outcome is evidence (better or worse from intervals).
    """
    A, B = cell[a], cell[b]
    # ``lower``: a better than b at the point estimates (in the metric's direction; False on a tie), the
    # direction compared with the paper's; ``better``: the counted verdict (None unless intervals decide)
    out: dict[str, Any] = {"a": a, "b": b, "difference": None, "seed_interval": None, "data_interval": None,
                           "better": None, "lower": None, "counted": False, "point_estimate": False}
    if A["by_construction"] or B["by_construction"]:
        return {**out, "outcome": "by construction", "word": BY_CONSTRUCTION_VERDICT}
    if A["mean"] is None or B["mean"] is None:
        return {**out, "outcome": "n/a", "word": "–"}
    higher_is_better = METRIC_SPECS[metric].higher_is_better
    diff = A["mean"] - B["mean"]
    seed_iv = _seed_interval(A, B, b)
    data_iv = None
    if a in draws and b in draws:
        data_iv = percentile_interval(draws[a] - draws[b])
        data_iv = data_iv if all(math.isfinite(v) for v in data_iv) else None
    out.update(seed_interval=seed_iv, data_interval=data_iv)
    point = compare(A["mean"], B["mean"], higher_is_better, tie_tolerance=TIE_TOLERANCE)
    out.update(difference=diff, lower=point.better)  # the point estimate's direction: what the paper's table gives
    if point.tie:
        return {**out, "outcome": "tie", "word": "tie"}
    intervals = [iv for iv in (seed_iv, data_iv) if iv is not None]
    if not intervals:
        word = "better" if point.better else "worse"
        return {**out, "outcome": word, "word": f"{word} (point estimate, no interval)", "point_estimate": True}
    verdicts = [compare(A["mean"], B["mean"], higher_is_better, interval=iv) for iv in intervals]
    if all(v.known and not v.tie for v in verdicts) and len({v.better for v in verdicts}) == 1:
        better = verdicts[0].better
        word = "better" if better else "worse"
        qual = "" if seed_iv is not None else " (1 seed: data interval only)"
        return {**out, "outcome": word, "word": word + qual, "better": better, "counted": True}
    return {**out, "outcome": "within interval", "word": "within interval"}


# ----------------------------------------------------------------------------- building
def _seed_rows(rows: list[dict[str, Any]], metric: str, gait: str, length: int | None) -> list[dict[str, Any]]:
    """The rows of one seed that give (metric, gait) a value: the row of ``length``, or every length with one."""
    sel = [r for r in rows if r.get("gait") == gait and (length is None or int(r["length"]) == int(length))]
    return [r for r in sel if _finite(r.get(metric)) and int(r.get("sequences", 1)) > 0]


def _seed_values(rows: list[dict[str, Any]], metric: str, gait: str, length: int | None) -> tuple[float | None, list[int]]:
    """One seed's value for (metric, gait): the row of ``length``, or the mean over every length with a value."""
    good = _seed_rows(rows, metric, gait, length)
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
    takes: dict[tuple[str, int], set[tuple[str, ...]]] = {}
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
                if PER_WINDOW in r:
                    takes.setdefault(key, set()).add(tuple(r[PER_WINDOW]["take"]))
    for key, counts in sorted(seqs.items()):
        if len(counts) > 1:
            problems.append(f"gait {key[0]!r}, length {key[1]}: different numbers of test sequences between runs "
                            f"{sorted(counts)} (not the same test windows)")
    for key, seen_takes in sorted(takes.items()):
        if len(seen_takes) > 1:
            problems.append(f"gait {key[0]!r}, length {key[1]}: the runs' test windows come from different takes")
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


def _gait_weights(rows_by: Mapping[str, list[list[dict[str, Any]]]], gait: str, resamples: int, seed: int
                  ) -> dict[int, np.ndarray] | None:
    """The bootstrap-over-takes weights of a gait's windows per length (shared by every method: the test windows
    are the same), or None when the rows carry no per-window values."""
    first = next(iter(rows_by.values()))[0]
    takes = {int(r["length"]): r[PER_WINDOW]["take"] for r in first
             if r.get("gait") == gait and PER_WINDOW in r and int(r.get("sequences", 0)) > 0}
    if not takes or resamples < 1:
        return None
    return take_weights(takes, resamples, seed)


def _method_draws(seeds: list[list[dict[str, Any]]], metric: str, gait: str, length: int | None,
                  weights: Mapping[int, np.ndarray]) -> np.ndarray | None:
    """A method's cell value in every bootstrap draw: each seed's mean over lengths of the resampled metric,
    then the mean over seeds (as the point estimate); None without per-window values."""
    pooled = POOLED.get(metric)
    per_seed = []
    for rows in seeds:
        good = _seed_rows(rows, metric, gait, length)
        if not good:
            continue
        if any(PER_WINDOW not in r or int(r["length"]) not in weights for r in good):
            return None
        if any(c not in r[PER_WINDOW] for r in good for c in (pooled or (metric,))):
            return None
        per_len = np.stack([weighted_metric(r[PER_WINDOW], metric, weights[int(r["length"])], pooled)
                            for r in good])
        # a draw with no window at a length the point estimate averages over leaves the statistic undefined (NaN,
        # dropped from the percentiles) rather than averaging fewer lengths: that would mix lengths, not data
        per_seed.append(per_len.mean(axis=0))
    if not per_seed:
        return None
    return np.mean(np.stack(per_seed), axis=0)


def _cell(rows_by: Mapping[str, list[list[dict[str, Any]]]], key: str, metric: str, gait: str, length: int | None,
          ground_truth: list[dict[str, Any]] | None, paper_reference: bool, endpoint_corrected: Sequence[str],
          weights: Mapping[int, np.ndarray] | None) -> dict[str, Any]:
    """One cell of a block: every method's mean and std over seeds and interval over data, the verdicts of
    :data:`PAIRS`, the ratios and the paper values."""
    cell: dict[str, Any] = {}
    used: set[int] = set()
    draws: dict[str, np.ndarray] = {}
    for m, seeds in rows_by.items():
        values = []
        for rows in seeds:
            v, ls = _seed_values(rows, metric, gait, length)
            if v is not None:
                values.append(v)
                used.update(ls)
        mean, std = mean_std(values)
        d = _method_draws(seeds, metric, gait, length, weights) if weights else None
        if d is not None:
            draws[m] = d
        data_iv = percentile_interval(d) if d is not None else None
        cell[m] = {"mean": mean, "std": std, "n_seeds": len(values), "values": values,
                   "by_construction": is_by_construction(m, metric, endpoint_corrected),
                   "data_interval": data_iv if data_iv and all(math.isfinite(v) for v in data_iv) else None}
    cell["vs"] = {f"{a}_vs_{b}": _pair(cell, a, b, metric, draws) for a, b in PAIRS if a in cell and b in cell}
    honest = not (cell["ours"]["by_construction"] or cell["rsmt"]["by_construction"])
    mo, mr = cell["ours"]["mean"], cell["rsmt"]["mean"]
    cell["ratio_ours_over_rsmt"] = mo / mr if honest and mo is not None and mr not in (None, 0.0) else None
    headline = cell["vs"]["ours_vs_rsmt"]
    cell["ours_better"], cell["ours_lower"] = headline["word"], headline["lower"]
    if "lerp" in cell:
        ml = cell["lerp"]["mean"]
        vs_lerp = cell["vs"]["ours_vs_lerp"]
        cell["ratio_ours_over_lerp"] = (mo / ml if vs_lerp["outcome"] != "by construction" and mo is not None
                                        and ml not in (None, 0.0) else None)
        cell["ours_beats_lerp"], cell["ours_vs_lerp"] = vs_lerp["better"], vs_lerp["word"]
    if ground_truth:
        gv, _ = _seed_values(ground_truth, metric, gait, length)
        cell["ground_truth"] = gv
    cell["lengths"] = sorted(used)
    if paper_reference and key in PAPER_TABLE1 and gait in PAPER_TABLE1[key]["rsmt"]:
        pr, po = PAPER_TABLE1[key]["rsmt"][gait], PAPER_TABLE1[key]["ours"][gait]
        cell["paper"] = {"rsmt": pr, "ours": po, "ratio_ours_over_rsmt": po / pr, "ours_better": po < pr}
        # directions are compared only where both are measured (not set by construction)
        cell["agrees_with_paper"] = None if cell["ours_lower"] is None else cell["ours_lower"] == (po < pr)
    else:
        cell["paper"] = None
        cell["agrees_with_paper"] = None
    return cell


def _tally(blocks: list[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Per comparison (``<a>_vs_<b>``), how many cells of every block gave each outcome."""
    out: dict[str, dict[str, int]] = {}
    for b in blocks:
        for cell in b["cells"].values():
            for name, v in cell["vs"].items():
                word = v["outcome"] + (" (point estimate)" if v["point_estimate"] else "")
                out.setdefault(name, {})
                out[name][word] = out[name].get(word, 0) + 1
    return out


def build_table1(rows_by_method_and_seed: Mapping[str, list[list[dict[str, Any]]]], paper_reference: bool = True, *,
                 length: int | None = None, provenance: Mapping[str, Any] | None = None,
                 gaits: Sequence[str] = TABLE_GAITS, strict: bool = True,
                 ground_truth: list[dict[str, Any]] | None = None,
                 endpoint_corrected: Sequence[str] | None = None, headline: str | None = None,
                 resamples: int = 1000, bootstrap_seed: int = 0) -> dict[str, Any]:
    """Table I (see the module docstring) as a JSON-ready dict; NaN / missing values are None.

    ``rows_by_method_and_seed``: ``{"rsmt": [rows, ...], "ours": [rows, ...]}``,
    one ``evaluate_inbetween`` row list per seed; ``"lerp"`` and ``"hold"``
    (the trivial baselines, one row list: they have no seed) and the fair arms
    (:data:`quadgen.vocabulary.TABLE1_ARMS`) are optional rows. ``ground_truth``:
    the rows of the test windows themselves, printed as the reference of the
    plausibility metrics. ``length``: one transition length, or None for the
    mean over all lengths. ``provenance``: run ids, commits, data hashes...
    printed under the table. ``strict``: a protocol difference between runs
    (context frames, number of test windows, lengths) raises ``ValueError``;
    with ``strict=False`` it is listed in ``warnings`` and printed with the
    table. ``endpoint_corrected``: the learned methods whose last frame is set
    to the target (None: :func:`quadgen.reports.table1_arms.endpoint_corrected_methods`
    of the profiles' settings, ours corrected and RSMT not). ``headline``: which
    configuration the row "ours" is (printed). ``resamples``: draws of the
    bootstrap over takes (0: no data intervals).
    """
    rows_by = _checked_rows(rows_by_method_and_seed)
    present = tuple(rows_by)
    problems = _check_protocol(rows_by, length)
    if problems and strict:
        raise ValueError("build_table1: the runs do not share one protocol:\n  " + "\n  ".join(problems))
    if endpoint_corrected is None:
        endpoint_corrected = endpoint_corrected_methods("linear", "none", [m for m in present if m in TABLE1_ARMS])
    endpoint_corrected = tuple(endpoint_corrected)

    all_rows = [r for m in present for seed in rows_by[m] for r in seed]
    lengths = sorted({int(r["length"]) for r in all_rows}) if length is None else [int(length)]
    contexts = sorted({int(r["context_frames"]) for r in all_rows if "context_frames" in r})
    weights = {g: _gait_weights(rows_by, g, resamples, bootstrap_seed) for g in gaits}
    blocks = []
    plausibility = []
    for key, label, metric in BLOCKS + PLAUSIBILITY_BLOCKS:
        cells = {g: _cell(rows_by, key, metric, g, length, ground_truth, paper_reference, endpoint_corrected,
                          weights[g]) for g in gaits}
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
        "mean ± sample std (n-1) over seeds, then [95 % interval over data]: a two-stage bootstrap over the test "
        "takes and over the windows within each take (quadgen.metrics.take_bootstrap), the same draws for every "
        "method; a draw without a window at one of the cell's lengths is dropped. A gait whose test windows come "
        "from one take has no between-take variation in its interval (see the windows per take).",
        "'A vs B': better / worse only when every interval of the difference excludes 0 (Welch's interval over "
        "seeds, a trivial baseline counting as a constant, and the bootstrap over takes); 'within interval' when "
        "one holds 0; 'point estimate' (1 seed, no per-window data) is not counted.",
        f"'{BY_CONSTRUCTION}': the method ends on the target because of how it is built (the lerp; a learned "
        "method with the target correction, which spreads the last frame's miss back over the transition), so "
        "its last-frame error, target reach and speed error say nothing about it; such cells are not ratios, "
        "not wins and not compared with the paper.",
        "RSMT = RSMT (Song et al. 2023) retrained here on the same data with the same budget "
        "(quadgen.baselines.rsmt; docs/RSMT_DIFFERENCES.md).",
    ]
    if headline:
        notes.insert(0, f"'ours' (the headline row) is {headline}")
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
        "endpoint_corrected": list(endpoint_corrected),
        "headline": headline,
        "blocks": blocks,
        "plausibility": plausibility,
        "tally": _tally(blocks + plausibility),
        "windows": _window_counts(all_rows, gaits),
        "windows_per_take": _take_counts(rows_by, gaits),
        "resamples": int(resamples),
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


def _take_counts(rows_by: Mapping[str, list[list[dict[str, Any]]]], gaits: Sequence[str]
                 ) -> dict[str, dict[str, dict[int, int]]]:
    """Test windows per gait, take and length (from the per-window values; empty without them)."""
    out: dict[str, dict[str, dict[int, int]]] = {g: {} for g in gaits}
    for r in next(iter(rows_by.values()))[0]:
        if r.get("gait") in out and PER_WINDOW in r:
            for take, k in take_counts(r[PER_WINDOW]["take"]).items():
                out[r["gait"]].setdefault(take, {})[int(r["length"])] = k
    return out


# ----------------------------------------------------------------------------- formatting
def _num(v: float | None, digits: int = 3) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def _pm(stats: dict[str, Any]) -> str:
    """``mean ± std [data interval]``, or :data:`BY_CONSTRUCTION` for a value the method is built to have."""
    if stats.get("by_construction") and stats["mean"] is not None:
        return BY_CONSTRUCTION
    if stats["mean"] is None:
        return "–"
    text = f"{stats['mean']:.3f}" if stats["std"] is None else f"{stats['mean']:.3f} ± {stats['std']:.3f}"
    iv = stats.get("data_interval")
    return text + (f" [{iv[0]:.3f}, {iv[1]:.3f}]" if iv else "")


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


def _pairs(table: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The comparisons of a block, in :data:`PAIRS` order."""
    first = next(iter(b["cells"].values()))
    return [f"{x}_vs_{y}" for x, y in PAIRS if f"{x}_vs_{y}" in first["vs"]]


def _pair_label(name: str) -> str:
    a, b = name.split("_vs_")
    return f"{METHOD_LABELS[a]} vs {METHOD_LABELS[b]}"


def _block_rows(table: dict[str, Any], b: dict[str, Any]) -> list[list[str]]:
    gaits, c = table["gaits"], b["cells"]
    rows = [[f"{b['label']}, {METHOD_LABELS[m]}"] + [_pm(c[g][m]) for g in gaits] for m in _methods(table)]
    if any(c[g].get("ground_truth") is not None for g in gaits):
        rows.append([f"{b['label']}, {METHOD_LABELS['ground_truth']}"]
                    + [_num(c[g].get("ground_truth")) for g in gaits])
    rows.append([f"{b['label']}, ours / RSMT"] + [_num(c[g]["ratio_ours_over_rsmt"]) for g in gaits])
    for name in _pairs(table, b):
        rows.append([f"{b['label']}, {_pair_label(name)}"] + [c[g]["vs"][name]["word"] for g in gaits])
    return rows


def _tally_rows(table: dict[str, Any]) -> list[list[str]]:
    outcomes = ["better", "worse", "within interval", "tie", "better (point estimate)", "worse (point estimate)",
                "by construction", "n/a"]
    rows = []
    for name, counts in table["tally"].items():
        rows.append([_pair_label(name)] + [str(counts.get(o, 0)) for o in outcomes])
    return rows


def _take_text(table: dict[str, Any]) -> list[str]:
    per_take = table.get("windows_per_take") or {}
    lines = []
    for g in table["gaits"]:
        takes = per_take.get(g) or {}
        if takes:
            lines.append(f"- {g}: " + "; ".join(f"{t} ({', '.join(f'{n}: {k}' for n, k in sorted(by_len.items()))})"
                                               for t, by_len in takes.items()))
    return lines


def table1_markdown(table: dict[str, Any]) -> str:
    gaits = table["gaits"]
    measured, plausibility, paper_rows, agree_rows, partial = [], [], [], [], []
    for b in _blocks(table, True):
        c = b["cells"]
        measured += _block_rows(table, b)
        for g in gaits:
            if c[g]["lengths"] != table["lengths"]:
                used = ", ".join(str(n) for n in c[g]["lengths"]) or "none"
                partial.append(f"{b['label']}, {g}: lengths {used} only (no test window of the others)")
        if table["paper_reference"]:
            for m in REQUIRED_METHODS:
                paper_rows.append([f"{b['label']}, {METHOD_LABELS[m]}"]
                                  + [_num(c[g]["paper"][m]) if c[g]["paper"] else "–" for g in gaits])
            agree_rows.append([f"{b['label']}"] + [
                _yes_no(c[g]["agrees_with_paper"]) if not c[g]["vs"]["ours_vs_rsmt"]["outcome"] == "by construction"
                else "not compared (by construction)" for g in gaits])
    for b in _blocks(table, False):
        plausibility += _block_rows(table, b)
    ctx = ", ".join(str(c) for c in table["context_frames"]) or "?"
    windows = table.get("windows") or {}
    out = [f"# {table['title']}", "",
           f"Metres; {table['length_text']}; {ctx} context frames; mean ± std over seeds ({_seed_text(table)})"
           + (f" [95 % interval over data: bootstrap over takes and windows, {table['resamples']} draws]"
              if table.get("windows_per_take") and any(table["windows_per_take"].values()) else "")
           + ". Lower is better.", ""]
    if table.get("headline"):
        out += [f"'ours' is {table['headline']}", ""]
    if table["warnings"]:
        out += ["**Protocol warnings** (the runs are not strictly comparable):", ""]
        out += [f"- {w}" for w in table["warnings"]] + [""]
    out += ["## Measured here", "", _md_table([""] + gaits, measured), ""]
    if windows:
        out += ["Test windows per gait (length: windows): "
                + "; ".join(f"{g} " + ", ".join(f"{n}: {k}" for n, k in sorted(windows[g].items()))
                            for g in gaits if g in windows), ""]
    takes = _take_text(table)
    if takes:
        out += ["Test windows per take (take (length: windows)), the blocks of the bootstrap over data:", ""]
        out += takes + [""]
    if partial:
        out += [f"- {p}" for p in partial] + [""]
    if plausibility:
        out += ["## Plausibility and style (same windows; lower is better unless said)", "",
                _md_table([""] + gaits, plausibility), ""]
    if table.get("tally"):
        out += ["## Verdicts counted over every block and gait", "",
                "Only 'better' and 'worse' are evidence; a cell set by construction is never a win or a loss.", "",
                _md_table(["comparison", "better", "worse", "within interval", "tie", "better (point est.)",
                           "worse (point est.)", "by construction", "n/a"], _tally_rows(table)), ""]
    if table["paper_reference"]:
        out += [f"## {PAPER_LABEL}", "", _md_table([""] + gaits, paper_rows), "",
                "Does the measured direction (ours lower than RSMT or not) agree with the paper's? "
                "Compared only where both values are measured, not set by construction.", "",
                _md_table([""] + gaits, agree_rows), ""]
    out += ["## Provenance", ""]
    out += [f"- **{k}**: {v}" for k, v in table["provenance"].items()] or ["- (none given)"]
    out += ["", "## Notes", ""] + [f"- {n}" for n in table["notes"]]
    return "\n".join(out) + "\n"


def table1_csv(table: dict[str, Any]) -> str:
    methods = _methods(table)
    blocks = _blocks(table, True) + _blocks(table, False)
    pairs = _pairs(table, blocks[0]) if blocks else []
    cols = ["block", "block_key", "metric", "gait", "lengths"]
    for m in methods:
        cols += [f"{m}_mean", f"{m}_std", f"{m}_seeds", f"{m}_data_lo", f"{m}_data_hi", f"{m}_by_construction"]
    cols += ["ground_truth", "ratio_ours_over_rsmt", "ours_better", "ratio_ours_over_lerp", "ours_beats_lerp"]
    for name in pairs:
        cols += [name, f"{name}_difference", f"{name}_seed_lo", f"{name}_seed_hi", f"{name}_data_lo",
                 f"{name}_data_hi"]
    if table["paper_reference"]:
        cols += ["paper_reference_not_measured_rsmt", "paper_reference_not_measured_ours",
                 "paper_reference_not_measured_ratio", "agrees_with_paper"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)

    def val(v):
        return "" if v is None else (repr(v) if isinstance(v, float) else v)

    def ends(iv):
        return [val(iv[0]), val(iv[1])] if iv else ["", ""]

    for b in blocks:
        for g in table["gaits"]:
            c = b["cells"][g]
            row = [b["label"], b["key"], b["metric"], g, " ".join(str(n) for n in c["lengths"])]
            for m in methods:
                row += [val(c[m]["mean"]), val(c[m]["std"]), c[m]["n_seeds"], *ends(c[m].get("data_interval")),
                        _yes_no(c[m].get("by_construction"))]
            row += [val(c.get("ground_truth")), val(c["ratio_ours_over_rsmt"]), c["ours_better"],
                    val(c.get("ratio_ours_over_lerp")), c.get("ours_vs_lerp", "")]
            for name in pairs:
                v = c["vs"][name]
                row += [v["word"], val(v["difference"]), *ends(v["seed_interval"]), *ends(v["data_interval"])]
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
        if stats.get("by_construction") and stats["mean"] is not None:
            return tex_escape(BY_CONSTRUCTION)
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
        for name in _pairs(table, b):
            lines.append(f"{tex_escape(b['label'])}, {tex_escape(_pair_label(name))} & "
                         + " & ".join(tex_escape(c[g]["vs"][name]["word"]) for g in gaits) + r" \\")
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
