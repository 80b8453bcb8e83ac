"""Learning tests of the in-between methods: the tiny generator and tiny RSMT (``configs/tiny.yaml``,
the 13 public A1 clips), each trained at several seeds and scored on fixed test windows against
hold-last-frame, the linear interpolation and an untrained control (one gradient step per network:
what a statistic reads when nothing was learnt). :mod:`tests.learning.stats` holds the statistics;
``python -m tests.learning.stats --seeds 0-6 --only generator,rsmt,generator_untrained,rsmt_untrained``
prints their distributions.

Thresholds come from seeds 0-6 measured on two instruction-set paths of one machine (an Intel Xeon
with AVX-512 and AMX, natively and with ATen / oneDNN / MKL forced to AVX2), and sit below the worst
seed by a margin; assertions are on the median over the seeds and on every seed against a looser bound.
"""

import statistics

import pytest

from .stats import generator_scores, over_seeds, rsmt_scores, summary

pytestmark = pytest.mark.learning

SEEDS = (0, 1, 2, 3, 4)


def _report(name: str, table: dict[str, list[float]]) -> None:
    for key, values in sorted(table.items()):
        s = summary(values)
        print(f"{name} {key}: per seed {[round(v, 4) for v in values]} (median {s['median']:.4f})")


def _median_and_worst(values, median_below: float, every_below: float, what: str) -> None:
    assert statistics.median(values) < median_below and max(values) < every_below, (what, values)


def test_tiny_generator_learns(dataset):
    """The tiny generator at seeds 0-4 (:func:`~tests.learning.stats.generator_scores`): test split,
    3 context + 10 frames, every 2nd start.

    What learning shows as, measured over seeds 0-6 (untrained control in brackets):

    * training losses, mean of the last quarter of the logged steps over the first quarter: CMoE
      0.17-0.21 (1.0), sampler 0.49-0.61 (1.0), PAE 0.56-0.76 (1.0), phase predictor 0.52-0.68 (1.0).
      Required: medians below 0.3 / 0.65 / 0.75 / 0.75 and every seed below 0.4 / 0.75 / 0.85 / 0.85.

    What does NOT show learning, and so is not claimed here:

    * beating hold-last on the test windows (whole transition 0.13-0.15 of hold) and reaching the target
      (last frame ~1e-7 of hold) are the sampler's linear target correction's doing: the untrained
      control scores 0.148 and ~1e-7. Hold-last plus that correction is the linear interpolation.
    * against the lerp, the tiny generator scores 0.89-1.02 (median 0.95; 3 of 14 seed-runs above 1.0),
      and the untrained control 1.006: at this budget a win over the lerp is not reliable, so the test
      only guards that the network's motion does not spoil the correction: median below 1.05 and every
      seed below 1.1 (a network whose output ignores the data, or a lost correction, scores 2.5x-3.5x,
      see the uncorrected ``raw_whole_vs_lerp`` the statistics print).
    """
    table = over_seeds(lambda seed, work: generator_scores(dataset, seed, work), SEEDS)
    _report("generator", table)
    for net, median_below, every_below in (("cmoe", 0.3, 0.4), ("sampler", 0.65, 0.75), ("pae", 0.75, 0.85),
                                           ("phase_predictor", 0.75, 0.85)):
        _median_and_worst(table[f"{net}_loss_last_over_first"], median_below, every_below, net)
    _median_and_worst(table["whole_vs_lerp"], 1.05, 1.1, "whole transition / lerp")
    # by construction of the target correction (not learning): the last frame is the target
    assert max(table["last_vs_hold"]) < 1e-5, table["last_vs_hold"]


def test_tiny_rsmt_learns(dataset):
    """Tiny RSMT at seeds 0-4 (:func:`~tests.learning.stats.rsmt_scores`): test split, 3 context + 7
    frames, every 2nd start; RSMT has no target correction, so its scores are the network's own.

    Measured over seeds 0-6, as a share of hold-last's error (untrained control in brackets): whole
    transition 0.362-0.411, median 0.380 (0.55); last frame 0.318-0.375, median 0.342 (0.51); the worst
    gait's whole transition 0.476-0.615 (0.70). Required: whole-transition median below 0.46 and every
    seed below 0.5; last-frame median below 0.44 and every seed below 0.47; every gait of every seed
    beats hold-last (below 1). The lerp is not beaten (RSMT 2.6-2.9x its error): not asserted."""
    table = over_seeds(lambda seed, work: rsmt_scores(dataset, seed, work), SEEDS)
    _report("rsmt", table)
    _median_and_worst(table["whole_vs_hold"], 0.46, 0.5, "whole transition / hold")
    _median_and_worst(table["last_vs_hold"], 0.44, 0.47, "last frame / hold")
    assert max(table["worst_gait_whole_vs_hold"]) < 1.0 and max(table["worst_gait_last_vs_hold"]) < 1.0, table
