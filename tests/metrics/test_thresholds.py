"""Stability thresholds (issue 22): Wilson intervals and a search that finds a planted threshold."""

import math

import numpy as np
import pytest
from scipy import stats

from quadgen.metrics.config import StatisticsConfig
from quadgen.metrics.thresholds import batched, find_threshold, wilson_interval


def logistic_trials(midpoint: float, width: float, harder: str = "higher"):
    """A batched trial whose success rate is ``1 / (1 + exp((level - midpoint) / width))`` (falling with the
    level; rising with it when ``harder`` is ``lower``), and that rate as a function."""
    sign = 1.0 if harder == "higher" else -1.0

    def rate(level: float) -> float:
        return 1.0 / (1.0 + math.exp(sign * (level - midpoint) / width))

    def trials(level: float, n: int, rng: np.random.Generator) -> int:
        return int((rng.random(n) < rate(level)).sum())

    return trials, rate


def planted(midpoint: float, width: float, target: float, harder: str = "higher") -> float:
    """The level where the logistic rate equals ``target``."""
    sign = 1.0 if harder == "higher" else -1.0
    return midpoint + sign * width * math.log(1.0 / target - 1.0)


def test_wilson_matches_hand_worked_values():
    # 15 of 20, z = 1.95996: centre (15 + z^2/2) / (20 + z^2) = 0.70970,
    # half z sqrt(15 * 5 / 20 + z^2 / 4) / (20 + z^2) = 0.17842
    assert wilson_interval(15, 20) == pytest.approx((0.53128, 0.88812), abs=5e-5)
    # 0 of 20: (0, z^2 / (20 + z^2)) = (0, 0.16113)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.16113), abs=5e-5)
    lo, hi = wilson_interval(20, 20)
    assert hi == 1.0 and lo == pytest.approx(1 - 0.16113, abs=5e-5)
    # a 90 % interval is inside the 95 % one
    lo90, hi90 = wilson_interval(15, 20, alpha=0.10)
    assert 0.53128 < lo90 < hi90 < 0.88812
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(21, 20)


def test_bisection_finds_a_planted_push_threshold_and_its_interval_covers_the_truth():
    trials, rate = logistic_trials(midpoint=0.83, width=0.05)
    truth = planted(0.83, 0.05, target=0.5)
    cfg = StatisticsConfig(search="bisection", ladder_levels=(0.0, 2.0), bisection_steps=6, trials_per_level=40,
                           success_target=0.5, seed=1)
    result = find_threshold(trials, cfg)
    assert result.method == "bisection" and result.censored is None
    assert abs(result.level - truth) < 0.1  # 2 * the width: where the rate is 0.12..0.88
    assert result.next_level > result.level
    assert result.next_level - result.level == pytest.approx(2.0 / 2 ** 6)
    at = result.at_level
    assert at.level == result.level and at.trials == 40 and at.rate >= 0.5
    assert at.lo <= rate(result.level) <= at.hi
    assert result.surely_passed <= truth <= result.surely_failed
    assert len(result.tested) == 2 + 6 and result.total_trials == 8 * 40


def test_the_search_is_reproducible_from_its_seed():
    trials, _ = logistic_trials(0.83, 0.05)
    cfg = StatisticsConfig(ladder_levels=(0.0, 2.0), seed=4)
    assert find_threshold(trials, cfg) == find_threshold(trials, cfg)


def test_over_many_searches_the_interval_at_the_level_covers_its_true_rate():
    trials, rate = logistic_trials(0.83, 0.05)
    truth = planted(0.83, 0.05, target=0.9)
    searches, covered, bracketed, errors = 100, 0, 0, []
    for seed in range(searches):
        cfg = StatisticsConfig(ladder_levels=(0.0, 2.0), trials_per_level=20, success_target=0.9, seed=seed)
        r = find_threshold(trials, cfg)
        covered += r.at_level.lo <= rate(r.level) <= r.at_level.hi
        lo = -math.inf if r.surely_passed is None else r.surely_passed
        hi = math.inf if r.surely_failed is None else r.surely_failed
        bracketed += lo <= truth <= hi
        errors.append(r.level - truth)
    floor = stats.binom.ppf(0.0005, searches, 0.95)  # 99.9 % lower bound of 95 % coverage
    assert covered >= floor and bracketed >= floor
    assert abs(np.mean(errors)) < 0.05 and np.std(errors) < 0.05


def test_a_ladder_finds_the_lowest_friction_when_lower_is_harder():
    trials, rate = logistic_trials(midpoint=0.35, width=0.03, harder="lower")
    truth = planted(0.35, 0.03, target=0.9, harder="lower")  # 0.416
    levels = tuple(round(0.1 + 0.05 * i, 2) for i in range(23))  # 0.10 .. 1.20
    cfg = StatisticsConfig(search="ladder", ladder_levels=levels, trials_per_level=30, success_target=0.9, seed=2)
    result = find_threshold(trials, cfg, harder="lower")
    assert result.method == "ladder" and result.censored is None
    # the easiest level (1.2) first, down the ladder to the first that fails, just below the passing one
    assert result.tested[0].level == 1.2 and not result.tested[-1].passed
    assert all(t.passed for t in result.tested[:-1])
    assert result.next_level == pytest.approx(result.level - 0.05)
    assert abs(result.level - truth) <= 0.1
    assert result.at_level.lo <= rate(result.level) <= result.at_level.hi


def test_censored_searches_say_which_end():
    always = lambda level, n, rng: n
    never = lambda level, n, rng: 0
    for search in ("ladder", "bisection"):
        cfg = StatisticsConfig(search=search, ladder_levels=(0.0, 1.0, 2.0))
        top = find_threshold(always, cfg)
        assert top.censored == "above" and top.level == 2.0 and top.next_level is None
        bottom = find_threshold(never, cfg)
        assert bottom.censored == "below" and bottom.level is None and bottom.at_level is None
        assert bottom.next_level == 0.0 and len(bottom.tested) == 1


def test_one_at_a_time_trials_are_batched_and_bad_counts_are_refused():
    calls = []

    def trial(level: float, rng: np.random.Generator) -> bool:
        calls.append(level)
        return level < 0.5

    cfg = StatisticsConfig(search="ladder", ladder_levels=(0.0, 0.25, 0.5, 0.75), trials_per_level=20)
    result = find_threshold(batched(trial), cfg)
    assert result.level == 0.25 and result.next_level == 0.5 and len(calls) == 3 * 20
    assert result.at_level.successes == 20
    with pytest.raises(ValueError, match="success count"):
        find_threshold(lambda level, n, rng: n + 1, cfg)
    with pytest.raises(ValueError, match="levels"):
        find_threshold(batched(trial), cfg, levels=(1.0, 0.0))
