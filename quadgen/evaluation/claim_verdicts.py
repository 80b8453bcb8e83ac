"""The paper's AMP claim decided over policy seeds: per gait, simulator and claim, generated against a control arm.

Issue 22: a single seed per cell cannot tell an arm gap from seed-to-seed noise, so each
verdict here reads the per-seed values of both arms (one number per trained policy), the
difference of their means with a ``1 - alpha`` interval (Welch or a seed-level bootstrap,
:mod:`quadgen.metrics.intervals`), Holm's correction over the family of comparisons
(gait x simulator x claim, one family per control arm by default: "generated against
mocap" and "generated against the time-scaled control" are separate questions) and the
smallest difference the seeds could have detected. The wording is "generated better",
"generated worse" or "no detectable difference", in the direction of the claim metric's
``higher_is_better`` (:data:`quadgen.metrics.spec.LOCOMOTION_SPECS`), through the project's
one verdict helper (:func:`quadgen.metrics.verdict.compare`, interval mode).

Pure functions of the result dictionaries (as :mod:`quadgen.evaluation.targets`): no
simulator, no files; the AMP report (:mod:`quadgen.evaluation.amp_report`) and the evaluation flow read them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from quadgen.metrics.config import StatisticsConfig
from quadgen.metrics.intervals import ArmDifference, arm_difference, holm
from quadgen.metrics.spec import LOCOMOTION_SPECS
from quadgen.metrics.verdict import NO_DETECTABLE_DIFFERENCE, compare

__all__ = ["ClaimComparison", "VERDICT_WORDS", "claim_verdicts", "comparisons_from_results"]

#: the verdict of a row, by :attr:`quadgen.metrics.verdict.Verdict.outcome` (None: too few seeds to test)
VERDICT_WORDS: dict[str | None, str] = {"better": "generated better", "worse": "generated worse",
                                        NO_DETECTABLE_DIFFERENCE: NO_DETECTABLE_DIFFERENCE,
                                        None: "untested (fewer than 2 seeds in an arm)"}


@dataclass(frozen=True)
class ClaimComparison:
    """One member of the family: the generated arm's per-seed values of ``claim`` against ``control``'s.

    ``claim``: a metric name; its direction is ``higher_is_better`` when given, else its
    :data:`quadgen.metrics.spec.LOCOMOTION_SPECS` entry's.
    """

    gait: str
    simulator: str
    claim: str
    control: str
    generated: tuple[float, ...]
    control_values: tuple[float, ...]
    higher_is_better: bool | None = None

    def direction(self) -> bool:
        if self.higher_is_better is not None:
            return self.higher_is_better
        spec = LOCOMOTION_SPECS.get(self.claim)
        if spec is None:
            raise ValueError(f"claim {self.claim!r}: not a metric of quadgen.metrics.spec.LOCOMOTION_SPECS and no "
                             f"higher_is_better given")
        return spec.higher_is_better


def comparisons_from_results(results: Sequence[Mapping[str, Any]], claims: Sequence[str],
                             controls: Sequence[str] = ("mocap", "timescaled")) -> list[ClaimComparison]:
    """The family from evaluation results (one dict per gait, arm, seed and simulator, with a
    ``metrics`` mapping, as :mod:`quadgen.evaluation.targets` reads them): per (gait, simulator)
    with a generated arm and per control arm present, each claim metric's finite per-seed values,
    in seed order (a seed missing the metric, or with a NaN, is left out of that claim)."""
    values: dict[tuple[str, str, str], list[tuple[Any, Mapping[str, Any]]]] = {}
    for r in results:
        values.setdefault((r["gait"], r["simulator"], r["arm"]), []).append((r.get("seed"), r.get("metrics") or {}))

    def seeds(key: tuple[str, str, str], claim: str) -> tuple[float, ...]:
        runs = sorted(values[key], key=lambda run: (run[0] is None, str(run[0])))
        picked = (run[1].get(claim) for run in runs)
        return tuple(float(v) for v in picked if isinstance(v, (int, float)) and math.isfinite(v))

    out = []
    for gait, sim in sorted({(g, s) for g, s, _ in values}):
        if (gait, sim, "generated") not in values:
            continue
        for control in controls:
            if (gait, sim, control) not in values:
                continue
            for claim in claims:
                out.append(ClaimComparison(gait, sim, claim, control, seeds((gait, sim, "generated"), claim),
                                           seeds((gait, sim, control), claim)))
    return out


def _difference(c: ClaimComparison, cfg: StatisticsConfig, index: int, alpha: float) -> ArmDifference | None:
    if not c.generated or not c.control_values:
        return None
    # each comparison its own bootstrap stream, reproducible from the config's seed and its place
    return arm_difference(c.generated, c.control_values, alpha, cfg.power, method=cfg.interval,
                          resamples=cfg.bootstrap_resamples, seed=cfg.seed + index, interval=cfg.bootstrap_interval)


def claim_verdicts(comparisons: Sequence[ClaimComparison], cfg: StatisticsConfig | None = None, *,
                   family_by: Sequence[str] = ("control",)) -> list[dict[str, Any]]:
    """One row per comparison, in the order given: the arm means and seed counts, ``difference``
    (generated - control) with its ``1 - alpha`` interval ``ci_lo``..``ci_hi``, ``p_value``, the
    Holm-adjusted ``p_holm`` over its family, ``mde`` (the minimum detectable effect at ``alpha``
    and ``cfg.power``), ``family_size`` and ``verdict`` (:data:`VERDICT_WORDS`), decided by
    ``p_holm <= alpha``. ``family_ci_lo``..``family_ci_hi``: the interval at ``1 - alpha / m``
    (Bonferroni, ``m`` the family size), which covers all ``m`` differences at once with
    probability at least ``1 - alpha``: the one to draw beside Holm's verdicts, since one that
    excludes 0 implies ``p <= alpha / m`` and so a Holm rejection (the converse does not hold:
    Holm's later steps reject at larger p-values).

    ``cfg``: alpha, power and the interval method (default :class:`StatisticsConfig`'s).
    ``family_by``: the fields whose values split the comparisons into families corrected
    separately (default: one family per control arm; ``()``: all comparisons one family). An
    untested comparison (an arm with fewer than 2 seeds) is not part of its family.
    """
    cfg = StatisticsConfig() if cfg is None else cfg
    for name in family_by:
        if name not in ("gait", "simulator", "claim", "control"):
            raise ValueError(f"family_by: {name!r} is not a field of ClaimComparison (gait, simulator, claim, control)")
    differences = [_difference(c, cfg, i, cfg.alpha) for i, c in enumerate(comparisons)]
    adjusted: list[float] = [math.nan] * len(comparisons)
    family_size = [0] * len(comparisons)
    families: dict[tuple[str, ...], list[int]] = {}
    for i, c in enumerate(comparisons):
        families.setdefault(tuple(getattr(c, name) for name in family_by), []).append(i)
    for members in families.values():
        correction = holm([math.nan if differences[i] is None else differences[i].p_value for i in members],
                          cfg.alpha)
        for i, p in zip(members, correction.adjusted):
            adjusted[i], family_size[i] = p, correction.m
    rows = []
    for i, (c, d, p_holm, m) in enumerate(zip(comparisons, differences, adjusted, family_size)):
        direction = c.direction()
        row: dict[str, Any] = {"gait": c.gait, "simulator": c.simulator, "claim": c.claim, "control": c.control,
                               "higher_is_better": direction, "generated_seeds": len(c.generated),
                               "control_seeds": len(c.control_values)}
        if d is None:
            row.update(generated_mean=None, control_mean=None, difference=None, ci_lo=None, ci_hi=None,
                       family_ci_lo=None, family_ci_hi=None, p_value=None, p_holm=None, mde=None, family_size=m,
                       method=None, verdict=VERDICT_WORDS[None])
            rows.append(row)
            continue
        v = compare(d.mean_a, d.mean_b, direction, interval=(d.lo, d.hi), p_value=p_holm, alpha=cfg.alpha)
        family = d if m <= 1 else _difference(c, cfg, i, cfg.alpha / m)
        row.update(generated_mean=d.mean_a, control_mean=d.mean_b, difference=d.estimate, ci_lo=d.lo, ci_hi=d.hi,
                   family_ci_lo=family.lo, family_ci_hi=family.hi,
                   p_value=d.p_value, p_holm=p_holm, mde=d.mde, family_size=m, method=d.method,
                   verdict=VERDICT_WORDS[v.outcome])
        rows.append(row)
    return rows
