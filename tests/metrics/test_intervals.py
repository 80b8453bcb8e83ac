"""Intervals over policy seeds (issue 22): Welch and bootstrap differences, the minimum detectable effect, Holm."""

import math

import numpy as np
import pytest
from scipy import stats

from quadgen.metrics.intervals import (bootstrap_difference, holm, minimum_detectable_effect, pooled_std,
                                       welch_difference)

#: vx RMSE of five seeds per arm, shaped like the trotting ablation (seed std 0.02 m/s)
GENERATED = [0.082, 0.110, 0.071, 0.095, 0.120]
MOCAP = [0.102, 0.140, 0.131, 0.125, 0.090]


def _binomial_bounds(draws: int, rate: float, tail: float = 0.0005) -> tuple[float, float]:
    """Two-sided 99.9 % range of a Binomial(draws, rate) count."""
    return stats.binom.ppf(tail, draws, rate), stats.binom.isf(tail, draws, rate)


def test_welch_matches_a_hand_computation_and_scipy():
    d = welch_difference(GENERATED, MOCAP)
    # by hand: means 0.0956 and 0.1176; sample variances 3.983e-4 and 4.353e-4
    va, vb = 3.983e-4 / 5, 4.353e-4 / 5
    se = math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va ** 2 / 4 + vb ** 2 / 4)
    assert d.estimate == pytest.approx(0.0956 - 0.1176, abs=1e-12)
    assert df == pytest.approx(7.984, abs=1e-3)
    assert d.hi - d.estimate == pytest.approx(stats.t.ppf(0.975, df) * se, rel=1e-3)
    reference = stats.ttest_ind(GENERATED, MOCAP, equal_var=False)
    ci = reference.confidence_interval(0.95)
    assert d.p_value == pytest.approx(reference.pvalue, rel=1e-12)
    assert (d.lo, d.hi) == pytest.approx((ci.low, ci.high), rel=1e-12)
    assert d.n_a == d.n_b == 5 and d.method == "welch"
    # a 90 % interval is narrower and inside the 95 % one
    narrow = welch_difference(GENERATED, MOCAP, alpha=0.10)
    assert d.lo < narrow.lo < narrow.hi < d.hi


def test_the_minimum_detectable_effect_is_blooms_formula_and_has_the_power_asked():
    spread = pooled_std(GENERATED, MOCAP)
    assert spread == pytest.approx(math.sqrt((3.983e-4 + 4.353e-4) / 2), rel=1e-3)
    # t(0.975, 8) = 2.306, t(0.8, 8) = 0.889: multiplier 3.195, times spread * sqrt(2/5)
    mde = minimum_detectable_effect(spread, 5, 5)
    assert mde == pytest.approx(3.1949 * spread * math.sqrt(0.4), rel=1e-4)
    assert welch_difference(GENERATED, MOCAP).mde == pytest.approx(mde, rel=1e-12)
    # the exact power of the pooled t test at a true difference of the MDE (non-central t)
    for n in (3, 5, 10):
        df, critical = 2 * n - 2, stats.t.ppf(0.975, 2 * n - 2)
        ncp = minimum_detectable_effect(1.0, n, n) / math.sqrt(2 / n)
        power = stats.nct.sf(critical, df, ncp) + stats.nct.cdf(-critical, df, ncp)
        assert 0.78 < power < 0.81
    # fewer seeds, a larger MDE; one seed, none
    assert minimum_detectable_effect(spread, 3, 3) > mde > minimum_detectable_effect(spread, 10, 10)
    assert math.isnan(minimum_detectable_effect(spread, 1, 5))


def test_welch_on_two_samples_of_one_distribution_errs_at_about_alpha():
    rng = np.random.default_rng(22)
    draws = 200
    false_positives = sum(welch_difference(rng.normal(0.1, 0.05, 5), rng.normal(0.1, 0.05, 5)).p_value <= 0.05
                          for _ in range(draws))
    lo, hi = _binomial_bounds(draws, 0.05)
    assert lo <= false_positives <= hi


def test_bootstrap_on_two_samples_of_one_distribution_errs_at_about_alpha_with_enough_seeds():
    rng = np.random.default_rng(23)
    draws = 200
    false_positives = sum(bootstrap_difference(rng.normal(0.1, 0.05, 12), rng.normal(0.1, 0.05, 12),
                                               resamples=1000, seed=i).p_value <= 0.05 for i in range(draws))
    lo, hi = _binomial_bounds(draws, 0.05)
    assert lo <= false_positives <= hi


@pytest.mark.parametrize("interval", ["percentile", "bca"])
def test_bootstrap_finds_a_clear_shift_and_is_reproducible(interval):
    rng = np.random.default_rng(5)
    a, b = rng.normal(0.30, 0.02, 5), rng.normal(0.10, 0.02, 5)
    d = bootstrap_difference(a, b, resamples=2000, seed=3, interval=interval)
    assert 0.0 < d.lo < d.estimate < d.hi
    assert d.p_value == pytest.approx(2 / 2001)  # no resample reaches 0: the smallest p the count allows
    assert d == bootstrap_difference(a, b, resamples=2000, seed=3, interval=interval)
    assert d.method == f"bootstrap-{interval}"
    # the percentile interval lies inside the range of resampled differences of means
    assert d.lo >= a.min() - b.max() and d.hi <= a.max() - b.min()


def test_constant_arms_and_single_seeds():
    d = welch_difference([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
    assert (d.lo, d.hi, d.p_value) == (0.0, 0.0, 1.0)
    d = bootstrap_difference([1.0, 1.0, 1.0], [0.5, 0.5, 0.5])
    assert (d.lo, d.hi, d.p_value) == (0.5, 0.5, 0.0)
    d = welch_difference([0.1], [0.2, 0.3])
    assert not d.tested and math.isnan(d.lo) and math.isnan(d.mde) and d.estimate == pytest.approx(-0.15)
    with pytest.raises(ValueError, match="finite"):
        welch_difference([0.1, math.nan], [0.2, 0.3])
    with pytest.raises(ValueError, match="no seed values"):
        welch_difference([], [0.2, 0.3])


def test_holm_matches_a_hand_worked_example():
    # sorted: 0.005 x 4 = 0.02, 0.01 x 3 = 0.03, 0.03 x 2 = 0.06, 0.04 x 1 = 0.04 -> max(0.06, 0.04) = 0.06
    result = holm([0.01, 0.04, 0.03, 0.005], alpha=0.05)
    assert result.adjusted == pytest.approx((0.03, 0.06, 0.06, 0.02))
    assert result.reject == (True, False, False, True) and result.m == 4
    # the step-down stops at the first p(i) above alpha / (m - i + 1): 0.03 > 0.05 / 2
    # capped at 1, NaN left out of the family (m = 2: 0.3 x 2 = 0.6, 0.7 x 1 -> 0.7)
    result = holm([0.7, math.nan, 0.3])
    assert result.adjusted[0] == pytest.approx(0.7) and result.adjusted[2] == pytest.approx(0.6)
    assert math.isnan(result.adjusted[1]) and result.reject == (False, False, False) and result.m == 2
    assert holm([0.6, 0.9]).adjusted == pytest.approx((1.0, 1.0))
    assert holm([]).m == 0


def test_holm_keeps_the_family_wise_error_rate():
    rng = np.random.default_rng(24)
    draws, family = 200, 8
    any_false = 0
    for _ in range(draws):
        p = [welch_difference(rng.normal(0, 1, 5), rng.normal(0, 1, 5)).p_value for _ in range(family)]
        any_false += any(holm(p).reject)
    # uncorrected, one of 8 would err in 1 - 0.95^8 = 34 % of the families
    assert any_false <= _binomial_bounds(draws, 0.05)[1]


def test_the_mean_interval_over_seeds_is_students_and_one_seed_has_none():
    from quadgen.metrics.intervals import mean_interval

    values = [0.12, 0.15, 0.09, 0.14, 0.11]
    mean, lo, hi = mean_interval(values, 0.05)
    expected = stats.t.interval(0.95, len(values) - 1, loc=np.mean(values), scale=stats.sem(values))
    assert mean == pytest.approx(np.mean(values)) and (lo, hi) == pytest.approx(expected)
    assert mean_interval([0.3])[0] == 0.3 and all(math.isnan(v) for v in mean_interval([0.3])[1:])
