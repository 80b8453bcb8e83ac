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

__all__ = ["Verdict", "compare"]


@dataclass(frozen=True)
class Verdict:
    """The outcome of :func:`compare` of ``a`` against ``b``.

    ``better``: ``a`` is strictly better than ``b`` in the metric's direction
    (False on a tie); None when a value or the direction is unknown (or NaN).
    ``tie``: the difference is within the tie tolerance. ``within_spread``:
    the difference is not larger than the spread given (None: no spread).
    ``difference``: ``a - b`` (None when unknown).
    """

    better: bool | None
    tie: bool = False
    within_spread: bool | None = None
    difference: float | None = None

    @property
    def known(self) -> bool:
        return self.better is not None


def _usable(v: float | None) -> bool:
    return v is not None and not math.isnan(v)


def compare(a: float | None, b: float | None, higher_is_better: bool | None, *, spread: float | None = None,
            tie_tolerance: float = 0.0) -> Verdict:
    """``a`` against ``b`` for a metric where higher (``higher_is_better``) or lower is better.

    A difference of at most ``tie_tolerance`` is a tie (0: only equal values);
    ``spread`` (e.g. the sum of the two standard deviations) marks a difference
    not larger than it as ``within_spread``.
    """
    if not (_usable(a) and _usable(b)) or higher_is_better is None:
        return Verdict(better=None, difference=None if not (_usable(a) and _usable(b)) else a - b)
    diff = a - b
    if math.isnan(diff):  # inf - inf
        return Verdict(better=None, difference=diff)
    tie = abs(diff) <= tie_tolerance
    better = not tie and ((diff > 0) == bool(higher_is_better))
    within = None if spread is None else abs(diff) <= spread
    return Verdict(better=better, tie=tie, within_spread=within, difference=diff)
