"""Stability as thresholds: the hardest level of a perturbation a policy still survives, with Wilson intervals.

Issue 22 replaces pass counts at three fixed conditions by, per policy, the largest lateral
push it survives, the lowest friction it walks on and the heaviest payload it carries. Each
is a search over one level (push speed, friction coefficient, payload mass) of a trial whose
success rate falls as the level gets harder:

* :func:`wilson_interval`: the Wilson score interval of ``k`` successes in ``n`` trials
  (Wilson 1927, "Probable inference, the law of succession, and statistical inference",
  JASA 22), which keeps its coverage near 0 and 1, where survival rates live;
* :func:`find_threshold`: a ladder (every level from the easiest, until one fails) or a
  bisection of a bracket, ``trials_per_level`` trials per tested level, a level passing with
  a success rate of at least the target; the result is the hardest passing level, the easiest
  failing one beyond it, every level's trials and the Wilson interval at the result.

Trials come batched: ``trials(level, n, rng) -> successes`` lets the caller run ``n`` robots
at once (one batched simulator reset and rollout per tested level); :func:`batched` wraps a
one-at-a-time ``trial(level, rng) -> bool``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal, Sequence

import numpy as np
from scipy import stats

from quadgen.metrics.config import StatisticsConfig

__all__ = ["Trial", "TrialBatch", "LevelTrials", "ThresholdResult", "wilson_interval", "batched", "find_threshold"]

#: one trial at a level: success or not
Trial = Callable[[float, np.random.Generator], bool]
#: ``n`` trials at a level at once: the number of successes
TrialBatch = Callable[[float, int, np.random.Generator], int]


def wilson_interval(successes: int, trials: int, alpha: float = 0.05) -> tuple[float, float]:
    """The Wilson score interval of a success rate, two-sided at ``1 - alpha``.

    With ``p = k / n`` and ``z`` the ``1 - alpha/2`` normal quantile:
    ``(p + z^2/(2n) -/+ z sqrt(p (1-p) / n + z^2 / (4 n^2))) / (1 + z^2/n)``.
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials >= 1, got {successes} of {trials}")
    z = float(stats.norm.ppf(1.0 - alpha / 2.0))
    n, p = float(trials), successes / trials
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2.0 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / denominator
    # clipped: at k = 0 or n the bound is 0 or 1 up to rounding
    return max(0.0, centre - half), min(1.0, centre + half)


def batched(trial: Trial) -> TrialBatch:
    """``trial(level, rng) -> bool`` as ``trials(level, n, rng) -> successes`` (one trial after another)."""

    def trials(level: float, n: int, rng: np.random.Generator) -> int:
        return sum(bool(trial(level, rng)) for _ in range(n))

    return trials


@dataclass(frozen=True)
class LevelTrials:
    """The trials at one tested level: ``successes`` of ``trials``, the Wilson interval
    ``lo``..``hi`` of the success rate, and whether the rate reached the target (``passed``)."""

    level: float
    trials: int
    successes: int
    lo: float
    hi: float
    passed: bool

    @property
    def rate(self) -> float:
        return self.successes / self.trials


@dataclass(frozen=True)
class ThresholdResult:
    """The outcome of :func:`find_threshold`.

    ``level``: the hardest tested level whose success rate reached ``target`` (None: not even the
    easiest did). ``next_level``: the easiest tested level beyond it that failed (None: none did);
    the threshold where the true rate crosses the target lies between the two, up to the trials'
    noise. ``at_level``: the trials at ``level`` with their Wilson interval. ``tested``: every
    tested level's trials, in the order run. ``censored``: ``below`` when no level passed,
    ``above`` when the hardest level passed (the threshold is past the searched range), else None.
    ``surely_passed`` / ``surely_failed``: the hardest tested level whose Wilson interval lies
    wholly at or above the target, and the easiest tested level harder than it whose interval lies
    wholly below (None: no such level; e.g. 20 of 20 successes, Wilson 0.84..1, cannot show a rate
    of 0.9). Together they bracket the threshold at the intervals' confidence, not just the noise
    of one bisection path.
    """

    level: float | None
    next_level: float | None
    at_level: LevelTrials | None
    tested: tuple[LevelTrials, ...]
    target: float
    method: str
    censored: Literal["below", "above"] | None
    surely_passed: float | None = None
    surely_failed: float | None = None

    @property
    def total_trials(self) -> int:
        return sum(t.trials for t in self.tested)


def find_threshold(trials: TrialBatch, cfg: StatisticsConfig | None = None, *,
                   levels: Sequence[float] | None = None, harder: Literal["higher", "lower"] = "higher",
                   rng: np.random.Generator | None = None) -> ThresholdResult:
    """The hardest level at which ``trials`` succeed at a rate of at least ``cfg.success_target``.

    ``cfg``: the search's settings (default :class:`StatisticsConfig`'s). ``levels`` (default
    ``cfg.ladder_levels``, increasing): the ladder, or the bracket (first and last) of a bisection
    (``cfg.search``). ``harder``: ``higher`` when a higher level is
    harder (a stronger push, a heavier payload: the largest passing level is sought), ``lower``
    when a lower one is (friction: the smallest). Each tested level runs
    ``cfg.trials_per_level`` trials, drawn from ``rng`` (default: seeded with ``cfg.seed``).

    Ladder: levels from the easiest on, stopping at the first that fails. Bisection: the easy end
    of the bracket, then the hard end (either deciding the result if it is censored), then
    ``cfg.bisection_steps`` halvings, each keeping the half whose ends pass and fail, so the
    threshold is bracketed to ``(hard - easy) / 2^steps``. Both assume the success rate falls
    monotonically with difficulty.
    """
    cfg = StatisticsConfig() if cfg is None else cfg
    if harder not in ("higher", "lower"):
        raise ValueError(f"harder must be 'higher' or 'lower', got {harder!r}")
    grid = tuple(float(v) for v in (cfg.ladder_levels if levels is None else levels))
    if len(grid) < 2 or not all(math.isfinite(v) for v in grid) or any(b <= a for a, b in zip(grid, grid[1:])):
        raise ValueError(f"levels must be two or more finite levels, strictly increasing, got {grid}")
    rng = np.random.default_rng(cfg.seed) if rng is None else rng
    easiest_first = grid if harder == "higher" else grid[::-1]
    tested: list[LevelTrials] = []

    def run(level: float) -> LevelTrials:
        n = cfg.trials_per_level
        k = trials(level, n, rng)
        if isinstance(k, (bool, np.bool_)) or int(k) != k or not 0 <= k <= n:
            raise ValueError(f"trials({level}, {n}, rng) must return a success count in 0..{n}, got {k!r}")
        k = int(k)
        lo, hi = wilson_interval(k, n, cfg.alpha)
        record = LevelTrials(level, n, k, lo, hi, k / n >= cfg.success_target)
        tested.append(record)
        return record

    # difficulty: larger is harder in either orientation
    difficulty = (lambda level: level) if harder == "higher" else (lambda level: -level)

    def result(passed: LevelTrials | None, failed: LevelTrials | None, method: str) -> ThresholdResult:
        censored = "below" if passed is None else "above" if failed is None else None
        sure = [t for t in tested if t.lo >= cfg.success_target]
        sure_pass = max(sure, key=lambda t: difficulty(t.level)) if sure else None
        fails = [t for t in tested if t.hi < cfg.success_target
                 and (sure_pass is None or difficulty(t.level) > difficulty(sure_pass.level))]
        sure_fail = min(fails, key=lambda t: difficulty(t.level)) if fails else None
        return ThresholdResult(None if passed is None else passed.level, None if failed is None else failed.level,
                               passed, tuple(tested), cfg.success_target, method, censored,
                               None if sure_pass is None else sure_pass.level,
                               None if sure_fail is None else sure_fail.level)

    if cfg.search == "ladder":
        last_pass = None
        for level in easiest_first:
            record = run(level)
            if not record.passed:
                return result(last_pass, record, "ladder")
            last_pass = record
        return result(last_pass, None, "ladder")

    easy, hard = run(easiest_first[0]), None
    if not easy.passed:
        return result(None, easy, "bisection")
    hard = run(easiest_first[-1])
    if hard.passed:
        return result(hard, None, "bisection")
    for _ in range(cfg.bisection_steps):
        middle = run(0.5 * (easy.level + hard.level))
        if middle.passed:
            easy = middle
        else:
            hard = middle
    return result(easy, hard, "bisection")
