"""Differences between two arms over policy seeds: a 95 % interval, a p-value, the smallest detectable difference.

A policy seed is one draw of training (issue 22: a rerun of the same code and seed
lands elsewhere), so the unit of these statistics is the seed: each arm gives one value
per seed (a seed's mean over its evaluation episodes), and the question is whether the
arms' means differ by more than the seed-to-seed spread explains.

* :func:`welch_difference`: Welch's unequal-variance t interval and test
  (Welch 1947, "The generalization of 'Student's' problem when several different
  population variances are involved", Biometrika 34), the default for the 3-5 seeds
  per arm the grid affords;
* :func:`bootstrap_difference`: a seed-level bootstrap (each arm's seeds resampled
  with replacement, separately; Efron & Tibshirani 1993, "An Introduction to the
  Bootstrap", ch. 13-14 for the percentile and BCa intervals), an interval that
  assumes no normality but is too narrow with very few seeds;
* :func:`minimum_detectable_effect`: the smallest true difference the seeds would
  detect with the given power;
* :func:`holm`: Holm's step-down correction of a family of p-values.

Every function takes plain sequences or numpy arrays of floats and returns a frozen
:class:`ArmDifference` or :class:`HolmResult`; arms with fewer than two seeds give an
``ArmDifference`` whose interval and p-value are NaN (no spread, so no test).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
from scipy import stats

__all__ = ["ArmDifference", "HolmResult", "welch_difference", "bootstrap_difference",
           "minimum_detectable_effect", "pooled_std", "holm", "arm_difference", "mean_interval"]


@dataclass(frozen=True)
class ArmDifference:
    """``mean(a) - mean(b)`` over seeds, with its two-sided ``1 - alpha`` interval.

    ``lo``, ``hi``: the interval (NaN when an arm has fewer than two seeds). ``p_value``:
    two-sided, of "no difference" (NaN likewise). ``mde``: the minimum detectable effect at
    ``alpha`` and the power asked (:func:`minimum_detectable_effect`; NaN likewise).
    ``method``: ``welch``, ``bootstrap-percentile`` or ``bootstrap-bca``. ``n_a``, ``n_b``:
    the seed counts; ``mean_a``, ``mean_b``, ``std_a``, ``std_b``: each arm's mean and
    sample standard deviation (ddof 1).
    """

    estimate: float
    lo: float
    hi: float
    p_value: float
    mde: float
    alpha: float
    method: str
    n_a: int
    n_b: int
    mean_a: float
    mean_b: float
    std_a: float
    std_b: float

    @property
    def tested(self) -> bool:
        """Both arms had the two seeds a spread needs."""
        return not math.isnan(self.p_value)


@dataclass(frozen=True)
class HolmResult:
    """Holm's correction of ``m`` p-values (NaN ones are not part of the family).

    ``adjusted``: the adjusted p-values, in the order given (NaN where the input was NaN);
    ``reject``: adjusted p-value ``<= alpha``; ``m``: the family size (non-NaN p-values).
    """

    adjusted: tuple[float, ...]
    reject: tuple[bool, ...]
    alpha: float
    m: int


def _seeds(values: Sequence[float], name: str) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64).reshape(-1)
    if x.size == 0:
        raise ValueError(f"{name}: no seed values")
    if not np.isfinite(x).all():
        raise ValueError(f"{name}: every seed value must be finite, got {x.tolist()}")
    return x


def _check_alpha(alpha: float, power: float = 0.8) -> None:
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    if not 0.0 < power < 1.0:
        raise ValueError(f"power must be in (0, 1), got {power}")


def _std(x: np.ndarray) -> float:
    return float(x.std(ddof=1)) if x.size > 1 else math.nan


def pooled_std(a: Sequence[float], b: Sequence[float]) -> float:
    """The pooled sample standard deviation ``sqrt(((n_a-1) s_a^2 + (n_b-1) s_b^2) / (n_a+n_b-2))``
    (NaN when an arm has fewer than two seeds)."""
    x, y = _seeds(a, "a"), _seeds(b, "b")
    if x.size < 2 or y.size < 2:
        return math.nan
    return math.sqrt(((x.size - 1) * x.var(ddof=1) + (y.size - 1) * y.var(ddof=1)) / (x.size + y.size - 2))


def minimum_detectable_effect(spread: float, n_a: int, n_b: int, alpha: float = 0.05, power: float = 0.8) -> float:
    """The smallest true difference of means a two-sided test at ``alpha`` detects with probability ``power``.

    ``MDE = (t[1 - alpha/2, df] + t[power, df]) * spread * sqrt(1/n_a + 1/n_b)``, ``df = n_a + n_b - 2``,
    with ``spread`` the pooled standard deviation of the seeds (:func:`pooled_std`) and ``t[q, df]``
    Student's t quantile. Source: Bloom (1995), "Minimum detectable effects: a simple way to report
    the statistical power of experimental designs", Evaluation Review 19(5), 547-556 (the multiplier
    ``t[1-alpha/2] + t[power]``, 1.96 + 0.84 = 2.80 for many seeds, 3.19 for 5 + 5 seeds); Cohen's
    (1988) two-sample power formula solved for the effect. The central-t approximation puts the
    exact power at the MDE (non-central t) a little below ``power`` for few seeds: 0.791 at 3 + 3
    seeds, 0.799 at 5 + 5, 0.800 from 10 + 10.
    """
    _check_alpha(alpha, power)
    if n_a < 2 or n_b < 2 or not math.isfinite(spread):
        return math.nan
    df = n_a + n_b - 2
    multiplier = stats.t.ppf(1.0 - alpha / 2.0, df) + stats.t.ppf(power, df)
    return float(multiplier * spread * math.sqrt(1.0 / n_a + 1.0 / n_b))


def _untested(x: np.ndarray, y: np.ndarray, alpha: float, method: str) -> ArmDifference:
    return ArmDifference(float(x.mean() - y.mean()), math.nan, math.nan, math.nan, math.nan, alpha, method,
                         int(x.size), int(y.size), float(x.mean()), float(y.mean()), _std(x), _std(y))


def welch_difference(a: Sequence[float], b: Sequence[float], alpha: float = 0.05,
                     power: float = 0.8) -> ArmDifference:
    """Welch's t interval and test of ``mean(a) - mean(b)``.

    ``se = sqrt(s_a^2/n_a + s_b^2/n_b)``, Welch-Satterthwaite degrees of freedom
    ``df = se^4 / ((s_a^2/n_a)^2/(n_a-1) + (s_b^2/n_b)^2/(n_b-1))``, interval
    ``estimate -/+ t[1-alpha/2, df] se``, p-value ``2 P(T_df > |estimate| / se)``; equal to
    ``scipy.stats.ttest_ind(a, b, equal_var=False)``. Both arms constant: the interval is the
    estimate itself, p = 1 when it is 0 and 0 otherwise.
    """
    _check_alpha(alpha, power)
    x, y = _seeds(a, "a"), _seeds(b, "b")
    if x.size < 2 or y.size < 2:
        return _untested(x, y, alpha, "welch")
    estimate = float(x.mean() - y.mean())
    va, vb = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se = math.sqrt(va + vb)
    mde = minimum_detectable_effect(pooled_std(x, y), x.size, y.size, alpha, power)
    if se == 0.0:
        p = 1.0 if estimate == 0.0 else 0.0
        lo = hi = estimate
    else:
        df = (va + vb) ** 2 / (va ** 2 / (x.size - 1) + vb ** 2 / (y.size - 1))
        half = float(stats.t.ppf(1.0 - alpha / 2.0, df)) * se
        lo, hi = estimate - half, estimate + half
        p = float(2.0 * stats.t.sf(abs(estimate) / se, df))
    return ArmDifference(estimate, lo, hi, p, mde, alpha, "welch", int(x.size), int(y.size),
                         float(x.mean()), float(y.mean()), _std(x), _std(y))


def _difference_of_means(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    return a.mean(axis=axis) - b.mean(axis=axis)


def bootstrap_difference(a: Sequence[float], b: Sequence[float], alpha: float = 0.05, power: float = 0.8, *,
                         resamples: int = 10_000, seed: int = 0,
                         interval: Literal["percentile", "bca"] = "percentile") -> ArmDifference:
    """A seed-level bootstrap interval and test of ``mean(a) - mean(b)``.

    Each of the ``resamples`` draws resamples each arm's seeds with replacement (separately,
    so each draw keeps the seed counts), all draws at once (:func:`scipy.stats.bootstrap`,
    vectorised, from ``numpy.random.default_rng(seed)``). ``interval``: the percentile
    interval or the bias-corrected and accelerated one (BCa, Efron 1987, JASA 82). The
    p-value inverts the percentile interval: ``2 min(#(d* <= 0) + 1, #(d* >= 0) + 1) /
    (resamples + 1)``, capped at 1 (Efron & Tibshirani 1993, sec. 16.4; the +1 counts the
    observed sample, so p is never 0). With 3-5 seeds a bootstrap interval is too narrow (a
    resample's variance is ``(n-1)/n`` of the sample's); :func:`welch_difference` is the
    default for that reason. The minimum detectable effect is Welch's (the same formula).
    """
    _check_alpha(alpha, power)
    if interval not in ("percentile", "bca"):
        raise ValueError(f"interval must be 'percentile' or 'bca', got {interval!r}")
    if resamples < 1:
        raise ValueError(f"resamples must be at least 1, got {resamples}")
    method = f"bootstrap-{interval}"
    x, y = _seeds(a, "a"), _seeds(b, "b")
    if x.size < 2 or y.size < 2:
        return _untested(x, y, alpha, method)
    estimate = float(x.mean() - y.mean())
    mde = minimum_detectable_effect(pooled_std(x, y), x.size, y.size, alpha, power)
    if np.ptp(x) == 0.0 and np.ptp(y) == 0.0:  # every resample equals the sample
        return ArmDifference(estimate, estimate, estimate, 1.0 if estimate == 0.0 else 0.0, mde, alpha, method,
                             int(x.size), int(y.size), float(x.mean()), float(y.mean()), 0.0, 0.0)
    result = stats.bootstrap((x, y), _difference_of_means, n_resamples=resamples, confidence_level=1.0 - alpha,
                             method="BCa" if interval == "bca" else "percentile", vectorized=True,
                             paired=False, rng=np.random.default_rng(seed))
    draws = np.asarray(result.bootstrap_distribution)
    below, above = int((draws <= 0.0).sum()), int((draws >= 0.0).sum())
    p = min(1.0, 2.0 * (min(below, above) + 1) / (draws.size + 1))
    lo, hi = float(result.confidence_interval.low), float(result.confidence_interval.high)
    return ArmDifference(estimate, lo, hi, p, mde, alpha, method, int(x.size), int(y.size),
                         float(x.mean()), float(y.mean()), _std(x), _std(y))


def arm_difference(a: Sequence[float], b: Sequence[float], alpha: float = 0.05, power: float = 0.8, *,
                   method: Literal["welch", "bootstrap"] = "welch", resamples: int = 10_000, seed: int = 0,
                   interval: Literal["percentile", "bca"] = "percentile") -> ArmDifference:
    """:func:`welch_difference` or :func:`bootstrap_difference`, as ``method`` says (a
    :class:`quadgen.metrics.config.StatisticsConfig`'s ``interval``)."""
    if method == "welch":
        return welch_difference(a, b, alpha, power)
    if method == "bootstrap":
        return bootstrap_difference(a, b, alpha, power, resamples=resamples, seed=seed, interval=interval)
    raise ValueError(f"method must be 'welch' or 'bootstrap', got {method!r}")


def holm(p_values: Sequence[float], alpha: float = 0.05) -> HolmResult:
    """Holm's step-down correction (Holm 1979, "A simple sequentially rejective multiple test
    procedure", Scand. J. Statistics 6), keeping the family-wise error rate at ``alpha``.

    With the ``m`` p-values sorted, ``p(1) <= ... <= p(m)``, the adjusted value of the i-th is
    ``max over j <= i of min(1, (m - j + 1) p(j))``; a hypothesis is rejected when its adjusted
    p-value is ``<= alpha`` (the same decisions as comparing ``p(i)`` with ``alpha / (m - i + 1)``
    and stopping at the first that fails). NaN p-values (untested comparisons) are left out of the
    family, adjusted to NaN and not rejected.
    """
    _check_alpha(alpha)
    p = np.asarray(p_values, dtype=np.float64).reshape(-1)
    if ((p < 0) | (p > 1)).any():
        raise ValueError(f"p-values must be in [0, 1], got {p.tolist()}")
    tested = np.flatnonzero(~np.isnan(p))
    m = int(tested.size)
    adjusted = np.full(p.shape, math.nan)
    if m:
        order = tested[np.argsort(p[tested], kind="stable")]
        scaled = np.minimum(1.0, (m - np.arange(m)) * p[order])
        adjusted[order] = np.maximum.accumulate(scaled)
    reject = tuple(bool(v <= alpha) for v in adjusted)  # NaN <= alpha is False
    return HolmResult(tuple(float(v) for v in adjusted), reject, alpha, m)


def mean_interval(values: Sequence[float], alpha: float = 0.05) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean of per-seed values and its two-sided ``1 - alpha`` Student t interval
    ``mean -/+ t[1 - alpha/2, n-1] s / sqrt(n)`` (NaN bounds with one seed: no spread to judge by)."""
    _check_alpha(alpha)
    x = _seeds(values, "values")
    mean = float(x.mean())
    if x.size < 2:
        return mean, math.nan, math.nan
    half = float(stats.t.ppf(1.0 - alpha / 2.0, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, mean - half, mean + half
