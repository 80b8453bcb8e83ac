"""The AMP comparison's long rows: per gait, simulator and metric, each arm's value, the difference, whose mean is ahead (not a verdict).

Rows come from :func:`quadgen.stages.evaluation.comparison_rows` (which says
each metric's direction) or from :func:`compare_arms` (one wide row list per
arm). :func:`amp_comparison_rows` checks them and adds
``generated_minus_mocap`` and ``point_leader`` (whose mean is ahead, by the metric's
direction, :func:`quadgen.metrics.verdict.compare`).
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping, Sequence

from quadgen.metrics.verdict import compare
from quadgen.reports.report_rows import records
from quadgen.vocabulary import ARMS, CONTROL_ARMS

__all__ = ["AMP_REQUIRED", "METRIC_DIRECTIONS", "amp_comparison_rows", "compare_arms", "metric_direction"]

AMP_REQUIRED = ("gait", "simulator", "metric", "mocap", "generated")
#: Optional control arms of the AMP comparison (quadgen.data.controls), shown when a row has them.
#: (substring of a metric name, higher is better), first match wins; unknown metrics are not judged
METRIC_DIRECTIONS: tuple[tuple[str, bool], ...] = (
    ("survival", True), ("alive", True), ("similarity", True), ("reward", True), ("success", True),
    ("rmse", False), ("error", False), ("fall", False), ("energy", False), ("cost", False), ("torque", False),
    ("slip", False),
)


def metric_direction(row: Mapping[str, Any]) -> bool | None:
    """Higher is better (True), lower (False) or unknown (None): the row's ``higher_is_better``, else the first
    :data:`METRIC_DIRECTIONS` substring of its metric's name."""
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


def _point_leader(generated: float | None, mocap: float | None, higher_is_better: bool | None,
                  spread: float | None) -> str:
    """Which arm's *mean* is ahead by the metric's direction: "generated" / "mocap" (+ " (within std)" when the
    difference is not larger than ``spread``), "tie", "n/a". A description of the point estimates, never a
    verdict: the verdicts come from intervals over seeds (:mod:`quadgen.evaluation.claim_verdicts`)."""
    v = compare(generated, mocap, higher_is_better, spread=spread)
    if not v.known:
        return "n/a"
    if v.tie:
        return "tie"
    word = "generated" if v.better else "mocap"
    return f"{word} (within std)" if v.within_spread else word


def amp_comparison_rows(rows: Any) -> list[dict[str, Any]]:
    """Checked comparison rows with ``generated_minus_mocap`` and ``point_leader`` (whose mean is ahead, by the
    metric's direction; "(within std)" when the difference is not larger than the sum of the stds given; not
    a verdict)."""
    out = []
    for i, r in enumerate(records(rows, "amp_comparison")):
        missing = [k for k in AMP_REQUIRED if k not in r]
        if missing:
            raise ValueError(f"report: amp_comparison row {i} lacks fields {missing} (needs {AMP_REQUIRED}): {r}")
        mocap, gen = _number(r, "mocap", i), _number(r, "generated", i)
        ms, gs = _number(r, "mocap_std", i), _number(r, "generated_std", i)
        diff = None if mocap is None or gen is None else gen - mocap
        hib = metric_direction(r)
        leader = _point_leader(gen, mocap, hib, None if ms is None or gs is None else ms + gs)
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
               "point_leader": leader})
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

