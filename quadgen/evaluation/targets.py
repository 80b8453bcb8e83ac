"""Issue 13's acceptance targets, read from evaluation results: per policy, did it meet them?

The evaluation (:func:`quadgen.stages.evaluation.evaluate_trained_policy`) runs the claims
experiments: ``tracking_commands`` forward speeds across the gait's range for
``seconds`` each, then the push, friction and payload thresholds at the middle speed.
This module turns one result per (gait, arm, seed, simulator) into rows a reader can check:

* ``per_command_rows``: per command, mean vx and the vx RMSE over living settled
  steps (the project's one tracking metric), falls with their Wilson interval;
* ``stability_rows``: per perturbation, the threshold and its trials;
* ``target_rows``: each target with its threshold, value and verdict;
* ``arm_verdicts``: per gait and simulator, the arm that met most targets (ties: the
  smaller worst per-command RMSE). Whether the generated arm beats mocap and the
  time-scaled control is decided over seeds, from intervals, by
  :mod:`quadgen.evaluation.claim_verdicts`, not here.

Pure functions of the result dictionaries: no simulator, no files.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from quadgen.metrics.intervals import mean_interval
from quadgen.vocabulary import ARMS

__all__ = ["AmpTargets", "per_command_rows", "stability_rows", "target_rows", "arm_verdicts", "over_seeds_rows"]


@dataclass(frozen=True)
class AmpTargets:
    """Thresholds of the AMP acceptance targets (``report.amp_targets``)."""

    #: vx RMSE over living settled steps at most this (m/s) at every tracking command.
    vx_tolerance: float = 0.15
    #: Fewest tracking commands the verdict needs.
    min_commands: int = 3
    #: Footfall similarity to the gait's test clips, at least.
    min_footfall_similarity: float = 0.8
    #: Tripod: contact fraction of the raised foot (FL), at most.
    max_raised_foot_contact: float = 0.05
    #: Episodes that must end without a fall in the simulator that did not train the policy.
    min_transfer_survival: float = 0.9
    #: The simulator the policies trained in; the others are transfer simulators.
    training_simulator: str = "mujoco"

    def __post_init__(self) -> None:
        checks = {"vx_tolerance": self.vx_tolerance > 0, "min_commands": self.min_commands >= 1,
                  "min_footfall_similarity": 0 <= self.min_footfall_similarity <= 1,
                  "max_raised_foot_contact": 0 <= self.max_raised_foot_contact <= 1,
                  "min_transfer_survival": 0 <= self.min_transfer_survival <= 1}
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"AmpTargets: out of range: {', '.join(bad)}")


def _finite(v: Any) -> float | None:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _who(r: Mapping[str, Any]) -> dict[str, Any]:
    return {"gait": r["gait"], "arm": r["arm"], "seed": r["seed"], "simulator": r["simulator"]}


def per_command_rows(results: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (policy, simulator, command): mean vx and vx RMSE over living settled steps, falls
    of episodes with the fall rate's Wilson interval."""
    rows = []
    for r in results:
        for t in r.get("tracking_table") or ():
            rows.append({**_who(r), "command_vx": float(t["command_vx"]), "mean_vx": _finite(t.get("mean_vx")),
                         "rmse_vx": _finite(t.get("rmse_vx")), "episodes": t.get("episodes"), "falls": t.get("falls"),
                         "fall_rate": _finite(t.get("fall_rate")), "fall_lo": _finite(t.get("fall_lo")),
                         "fall_hi": _finite(t.get("fall_hi"))})
    return rows


def stability_rows(results: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per (policy, simulator, perturbation): the threshold, the failing level beyond it, the
    trials and Wilson interval at it, whether the search range cut it off (``censored``)."""
    rows = []
    for r in results:
        for s in r.get("stability_table") or ():
            rows.append({**_who(r), **{k: (_finite(v) if isinstance(v, float) else v) for k, v in s.items()
                                       if k != "tested"}})
    return rows


#: The per-policy numbers summarised over seeds (metric name, what it is), besides the per-command tracking.
SEED_SUMMARY = (("claims_fall_rate", "fall rate of the tracking episodes"),
                ("claims_push_threshold", "largest push survived (m/s)"),
                ("claims_friction_threshold", "lowest friction walked on"),
                ("claims_payload_threshold", "heaviest payload carried (kg)"),
                ("claims_footfall_similarity", "footfall similarity"))


def over_seeds_rows(results: Sequence[Mapping[str, Any]], alpha: float = 0.05) -> list[dict[str, Any]]:
    """Per (gait, arm, simulator): the vx RMSE of each tracking command, then falls, the three
    thresholds and footfall similarity (:data:`SEED_SUMMARY`), each as the mean over policy seeds with
    its ``1 - alpha`` t interval ``lo``..``hi`` (None with one seed) and the seed count."""
    values: dict[tuple[str, str, str, str], list[float]] = {}
    for r in results:
        key = (r["gait"], r["arm"], r["simulator"])
        for t in r.get("tracking_table") or ():
            if _finite(t.get("rmse_vx")) is not None:
                values.setdefault(key + (f"vx RMSE at {float(t['command_vx']):g} m/s",), []).append(float(t["rmse_vx"]))
        for name, label in SEED_SUMMARY:
            v = _finite((r.get("metrics") or {}).get(name))
            if v is not None:
                values.setdefault(key + (label,), []).append(v)
    order = {a: i for i, a in enumerate(ARMS)}
    rows = []
    for (gait, arm, sim, quantity), vals in sorted(values.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 99),
                                                                                 kv[0][2])):
        mean, lo, hi = mean_interval(vals, alpha)
        rows.append({"gait": gait, "arm": arm, "simulator": sim, "quantity": quantity, "seeds": len(vals),
                     "mean": mean, "lo": _finite(lo), "hi": _finite(hi)})
    return rows


def _target(who: dict[str, Any], name: str, value: float | None, threshold: float, at_most: bool) -> dict[str, Any]:
    met = None if value is None else (value <= threshold if at_most else value >= threshold)
    return {**who, "target": name, "value": value, "threshold": threshold,
            "direction": "<=" if at_most else ">=", "met": met}


def target_rows(results: Sequence[Mapping[str, Any]], targets: AmpTargets = AmpTargets()) -> list[dict[str, Any]]:
    """The targets of each (policy, simulator). In the training simulator: the worst per-command vx
    RMSE over the tracking commands (a missing command counts as unmet), no fall in any tracking episode,
    footfall similarity and, for tripod, the raised foot's contact fraction. In a transfer
    simulator: the share of tracking episodes that end on their feet."""
    rows = []
    for r in results:
        who = _who(r)
        m = r.get("metrics") or {}
        if r["simulator"] == targets.training_simulator:
            table = r.get("tracking_table") or []
            errors = [float(t["rmse_vx"]) for t in table if _finite(t.get("rmse_vx")) is not None]
            worst = max(errors) if len(errors) >= targets.min_commands and len(errors) == len(table) else None
            rows.append(_target(who, "worst per-command vx RMSE (m/s)", worst, targets.vx_tolerance, True))
            rows.append(_target(who, "tracking episodes with a fall", _finite(m.get("claims_fall_rate")), 0.0, True))
            rows.append(_target(who, "footfall similarity", _finite(m.get("claims_footfall_similarity")),
                                targets.min_footfall_similarity, False))
            if r["gait"] == "tripod":
                rows.append(_target(who, "raised foot contact fraction",
                                    _finite(m.get("claims_raised_foot_contact_fraction")),
                                    targets.max_raised_foot_contact, True))
        else:
            fall = _finite(m.get("claims_fall_rate"))
            rows.append(_target(who, "episodes survived", None if fall is None else 1.0 - fall,
                                targets.min_transfer_survival, False))
    return rows


def _score(rows: Sequence[Mapping[str, Any]]) -> tuple[int, int]:
    return sum(1 for t in rows if t["met"]), len(rows)


def _mean(values: Sequence[float]) -> float | None:
    values = [v for v in values if v is not None]
    return sum(values) / len(values) if values else None


def arm_verdicts(results: Sequence[Mapping[str, Any]], targets: AmpTargets = AmpTargets()) -> list[dict[str, Any]]:
    """Per (gait, simulator): targets met per arm (over its seeds), its seed count and the arm that met
    most (ties: the smaller mean worst per-command vx RMSE). The paper's claim itself, generated
    against mocap and against the time-scaled control, is decided from intervals over seeds
    (:func:`quadgen.evaluation.claim_verdicts.claim_verdicts`)."""
    by_key: dict[tuple[str, str, str], list[Mapping[str, Any]]] = {}
    for r in results:
        by_key.setdefault((r["gait"], r["simulator"], r["arm"]), []).append(r)
    all_targets = target_rows(results, targets)
    out = []
    for gait, sim in sorted({(g, s) for g, s, _ in by_key}):
        arms = [a for a in ARMS if (gait, sim, a) in by_key]
        row: dict[str, Any] = {"gait": gait, "simulator": sim}
        ranking = []
        for arm in arms:
            runs = by_key[(gait, sim, arm)]
            met, total = _score([t for t in all_targets if (t["gait"], t["simulator"], t["arm"]) == (gait, sim, arm)])
            worst = _mean([_finite((r.get("metrics") or {}).get("claims_track_vx_worst_rmse")) for r in runs])
            row[f"{arm}_targets_met"] = f"{met}/{total}"
            row[f"{arm}_seeds"] = len(runs)
            row[f"{arm}_worst_rmse_vx"] = worst
            ranking.append((-met, math.inf if worst is None else worst, arm))
        row["most_targets"] = min(ranking)[2] if ranking else None
        out.append(row)
    return out
