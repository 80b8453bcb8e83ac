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
