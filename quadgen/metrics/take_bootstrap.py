"""Intervals over the test data: a two-stage block bootstrap over takes, then over windows within takes.

The in-between test windows of a gait come from one or two takes and overlap
(a window every 5 frames of 20-50-frame windows), so they are far from
independent: a bootstrap over windows treats 87 overlapping pacing windows as 87
draws and gives an interval that is too narrow. The unit of independent data is
the take (one capture session). This module resamples it in two stages (Davison &
Hinkley 1997, "Bootstrap Methods and their Application", sec. 3.8, the two-stage
bootstrap of clustered data; Field & Welsh 2007, "Bootstrapping clustered data",
JRSS B 69): each draw takes the takes with replacement, then, within each drawn
take, as many windows as it has, with replacement. With a single take the first
stage is the identity and only the within-take variation is left: the interval
then says nothing about another take, and the counts per take shown beside it
say so.

A draw is a weight per window (how often it was drawn), so a metric of every
draw is one matrix product: a mean over windows is ``W @ x / W.sum(1)``, a pooled
ratio (:data:`quadgen.metrics.spec.POOLED`) ``W @ num / W @ den``. The same draws
are applied to every method (the test windows are the same for all), so the
interval of a difference between methods is paired.
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np

__all__ = ["PER_WINDOW", "take_weights", "weighted_metric", "percentile_interval", "take_counts"]

#: the key of an in-between benchmark row (:func:`quadgen.metrics.inbetween.evaluate_inbetween`) holding every
#: window's values and its take, ``{"take": [...], "<column>": [...]}`` (the per-sequence columns of
#: :func:`quadgen.metrics.inbetween.per_sequence_metrics`): what this bootstrap resamples. Not a table column.
PER_WINDOW = "per_window"


def take_counts(takes: Sequence[str]) -> dict[str, int]:
    """Windows per take, in the order the takes first appear."""
    out: dict[str, int] = {}
    for t in takes:
        out[t] = out.get(t, 0) + 1
    return out


def take_weights(takes_by_length: Mapping[int, Sequence[str]], resamples: int, seed: int = 0
                 ) -> dict[int, np.ndarray]:
    """Per transition length, the window weights (resamples, windows) of a two-stage bootstrap.

    ``takes_by_length``: each length's windows, as the take each came from. The takes are drawn
    once per resample for all lengths (a take drawn twice counts twice at every length); then,
    at each length, each drawn take's windows are drawn with replacement, as many as it has.
    """
    if resamples < 1:
        raise ValueError(f"take_weights: resamples must be >= 1, got {resamples}")
    rng = np.random.default_rng(seed)
    all_takes = sorted({t for takes in takes_by_length.values() for t in takes})
    if not all_takes:
        return {int(n): np.zeros((resamples, 0)) for n in takes_by_length}
    # stage 1: how often each take is drawn, (resamples, K)
    take_draws = rng.multinomial(len(all_takes), np.full(len(all_takes), 1.0 / len(all_takes)), size=resamples)
    out = {}
    for n, takes in takes_by_length.items():
        takes = list(takes)
        w = np.zeros((resamples, len(takes)))
        for k, take in enumerate(all_takes):
            idx = np.flatnonzero(np.asarray(takes, dtype=object) == take)
            if idx.size == 0:
                continue
            # stage 2: within the take, (count x windows of the take) windows with replacement, every resample at once
            w[:, idx] = rng.multinomial(take_draws[:, k] * idx.size, np.full(idx.size, 1.0 / idx.size))
        out[int(n)] = w
    return out


def weighted_metric(per_window: Mapping[str, Sequence[float]], metric: str, weights: np.ndarray,
                    pooled: tuple[str, str] | None = None) -> np.ndarray:
    """A metric of every resample (resamples,): the weighted mean of ``per_window[metric]``, or with
    ``pooled = (num, den)`` the ratio of weighted sums; NaN where a resample has no weight (or no
    denominator)."""
    if pooled:
        num = weights @ np.asarray(per_window[pooled[0]], dtype=np.float64)
        den = weights @ np.asarray(per_window[pooled[1]], dtype=np.float64)
    else:
        num = weights @ np.asarray(per_window[metric], dtype=np.float64)
        den = weights.sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def percentile_interval(draws: np.ndarray, alpha: float = 0.05) -> tuple[float, float]:
    """The ``1 - alpha`` percentile interval of the finite draws; (NaN, NaN) when none is finite."""
    d = np.asarray(draws, dtype=np.float64)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return math.nan, math.nan
    lo, hi = np.quantile(d, [alpha / 2.0, 1.0 - alpha / 2.0])
    return float(lo), float(hi)
