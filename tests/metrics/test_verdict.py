"""The one comparison behind Table I's, the AMP report's and the arm verdicts."""

import math

from quadgen.metrics.verdict import compare


def test_direction_decides_which_value_is_better():
    assert compare(0.1, 0.2, higher_is_better=False).better is True
    assert compare(0.1, 0.2, higher_is_better=True).better is False
    assert compare(0.3, 0.2, higher_is_better=True).better is True
    assert compare(0.3, 0.2, higher_is_better=False).difference == 0.3 - 0.2


def test_ties_are_not_wins():
    v = compare(0.2, 0.2, higher_is_better=False)
    assert v.tie and v.better is False
    v = compare(0.2, 0.2 + 5e-7, higher_is_better=False, tie_tolerance=1e-6)
    assert v.tie and v.better is False
    assert not compare(0.2, 0.2 + 5e-6, higher_is_better=False, tie_tolerance=1e-6).tie


def test_spread_marks_small_differences():
    assert compare(0.10, 0.12, False, spread=0.03).within_spread is True
    assert compare(0.10, 0.12, False, spread=0.01).within_spread is False
    assert compare(0.10, 0.12, False).within_spread is None


def test_unknown_values_or_direction_give_no_verdict():
    assert compare(None, 0.1, False).better is None
    assert compare(math.nan, 0.1, False).better is None
    v = compare(0.2, 0.1, None)
    assert v.better is None and not v.known and v.difference == 0.2 - 0.1


def test_interval_mode_decides_by_the_corrected_p_value_in_the_metrics_direction():
    # generated 0.08 m/s vx RMSE against mocap 0.12 (lower is better), interval of the difference below 0
    v = compare(0.08, 0.12, higher_is_better=False, interval=(-0.06, -0.02), p_value=0.01)
    assert v.better is True and v.outcome == "better" and v.difference == 0.08 - 0.12
    assert v.interval == (-0.06, -0.02) and v.p_value == 0.01
    # the same numbers for a metric where higher is better: worse
    assert compare(0.08, 0.12, higher_is_better=True, interval=(-0.06, -0.02), p_value=0.01).outcome == "worse"
    # Holm raised the p-value above alpha: no detectable difference, though the raw interval excludes 0
    v = compare(0.08, 0.12, higher_is_better=False, interval=(-0.06, -0.02), p_value=0.08)
    assert v.tie and v.better is False and v.outcome == "no detectable difference"
    # without a p-value the interval decides
    assert compare(0.08, 0.12, False, interval=(-0.06, 0.01)).outcome == "no detectable difference"
    assert compare(0.18, 0.12, False, interval=(0.02, 0.1)).outcome == "worse"


def test_interval_mode_without_a_test_gives_no_verdict_and_point_mode_keeps_its_words():
    assert compare(0.1, 0.2, False, interval=(math.nan, math.nan)).outcome is None
    assert compare(0.1, 0.2, False, interval=(-0.2, -0.05), p_value=math.nan).better is None
    assert compare(0.1, 0.2, None, interval=(-0.2, -0.05), p_value=0.01).better is None
    # point mode: unchanged fields, its outcome says tie rather than "no detectable difference"
    v = compare(0.2, 0.2, higher_is_better=False)
    assert v.outcome == "tie" and v.interval is None and v.p_value is None
    assert compare(0.1, 0.2, False).outcome == "better" and compare(0.3, 0.2, False).outcome == "worse"
