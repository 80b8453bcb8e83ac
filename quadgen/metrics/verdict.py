"""Is one value better than another? The one comparison behind every verdict of the project.

Table I ("ours better than RSMT?", "ours better than lerp?",
:mod:`quadgen.reports.table1`), the AMP comparison ("which arm is better",
:mod:`quadgen.reports.amp_comparison`) and the AMP arm verdicts
(:func:`quadgen.evaluation.targets.arm_verdicts`) each word the answer their
own way; the comparison itself -- direction, ties, a difference lost in the
spread -- is :func:`compare`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Verdict", "compare", "NO_DETECTABLE_DIFFERENCE"]

#: the interval mode's outcome when the difference is not told apart from the seeds' spread
NO_DETECTABLE_DIFFERENCE = "no detectable difference"


@dataclass(frozen=True)
class Verdict:
    """The outcome of :func:`compare` of ``a`` against ``b``.

    ``better``: ``a`` is strictly better than ``b`` in the metric's direction
    (False on a tie); None when a value or the direction is unknown (or NaN).
    ``tie``: the difference is within the tie tolerance. ``within_spread``:
    the difference is not larger than the spread given (None: no spread).
    ``difference``: ``a - b`` (None when unknown).

    Interval mode only (else None): ``interval``, the ``(lo, hi)`` interval of ``a - b``;
    ``p_value``, the (corrected) p-value it was decided by; ``tie`` then means "no detectable
    difference".
    """

    better: bool | None
    tie: bool = False
    within_spread: bool | None = None
    difference: float | None = None
    interval: tuple[float, float] | None = None
    p_value: float | None = None

    @property
    def known(self) -> bool:
        return self.better is not None

    @property
    def outcome(self) -> str | None:
        """``better``, ``worse``, and ``tie`` (point mode) or ``no detectable difference``
        (interval mode); None when unknown."""
        if self.better is None:
            return None
        if self.better:
            return "better"
        if not self.tie:
            return "worse"
        return NO_DETECTABLE_DIFFERENCE if self.interval is not None else "tie"


def _usable(v: float | None) -> bool:
    return v is not None and not math.isnan(v)


def compare(a: float | None, b: float | None, higher_is_better: bool | None, *, spread: float | None = None,
            tie_tolerance: float = 0.0, interval: tuple[float, float] | None = None, p_value: float | None = None,
            alpha: float = 0.05) -> Verdict:
    """``a`` against ``b`` for a metric where higher (``higher_is_better``) or lower is better.

    Point mode (no ``interval``): a difference of at most ``tie_tolerance`` is a tie (0: only
    equal values); ``spread`` (e.g. the sum of the two standard deviations) marks a difference
    not larger than it as ``within_spread``.

    Interval mode (``interval``: the ``(lo, hi)`` interval of ``a - b``, e.g. of the arm means
    over seeds): the difference is detected when ``p_value`` (e.g. Holm-adjusted) is at most
    ``alpha``, or, without a p-value, when the interval excludes 0; a difference not detected is a
    tie ("no detectable difference"). A NaN interval or p-value (too few seeds) gives no verdict.
    """
    if interval is not None:
        return _compare_interval(a, b, higher_is_better, interval, p_value, alpha)
    if not (_usable(a) and _usable(b)) or higher_is_better is None:
        return Verdict(better=None, difference=None if not (_usable(a) and _usable(b)) else a - b)
    diff = a - b
    if math.isnan(diff):  # inf - inf
        return Verdict(better=None, difference=diff)
    tie = abs(diff) <= tie_tolerance
    better = not tie and ((diff > 0) == bool(higher_is_better))
    within = None if spread is None else abs(diff) <= spread
    return Verdict(better=better, tie=tie, within_spread=within, difference=diff)


def _compare_interval(a: float | None, b: float | None, higher_is_better: bool | None,
                      interval: tuple[float, float], p_value: float | None, alpha: float) -> Verdict:
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    lo, hi = (float(v) for v in interval)
    if not (math.isnan(lo) or math.isnan(hi)) and lo > hi:
        raise ValueError(f"interval must be (lo, hi) with lo <= hi, got {interval}")
    diff = a - b if _usable(a) and _usable(b) else None
    unknown = (diff is None or math.isnan(diff) or higher_is_better is None or math.isnan(lo) or math.isnan(hi)
               or (p_value is not None and math.isnan(p_value)))
    if unknown:
        return Verdict(better=None, difference=diff, interval=(lo, hi), p_value=p_value)
    detected = p_value <= alpha if p_value is not None else (lo > 0.0 or hi < 0.0)
    better = detected and ((diff > 0) == bool(higher_is_better))
    return Verdict(better=better, tie=not detected, difference=diff, interval=(lo, hi), p_value=p_value)
