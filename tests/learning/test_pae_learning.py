"""The PAE learns a sine's frequency and phase speed, measured over seeds (synthetic data, exact control)."""

import statistics

import pytest

from .stats import over_seeds, pae_sine, summary

pytestmark = pytest.mark.learning

SEEDS = tuple(range(7))


def test_pae_learns_sine_frequency():
    """A PAE with 2 phase channels trained 100 AdamW steps on 3-channel sines of 2 Hz with random phases
    (:func:`~tests.learning.stats.pae_sine`). Measured over seeds 0-9, identical on both instruction-set
    paths: final loss 0.008-0.029 of the first (median 0.02); both channels strong (amplitude > 0.1)
    every seed; the learned frequency's worst relative error 0.013-0.303 (median 0.06; 3 of 10 seeds above
    0.1, so the single-seed bound of 0.1 it replaced held by luck of seed 0); the phase's advance speed
    0.009-0.086 (median 0.027).

    Required over seeds 0-6: loss ratio median < 0.05 and every seed < 0.1; a strong channel every seed;
    frequency error median < 0.12 and every seed < 0.45; phase-speed error median < 0.06 and every seed
    < 0.15. An untrained PAE is not near 2 Hz at all (its FFT frequency comes from random weights)."""
    table = over_seeds(lambda seed, _: pae_sine(seed), SEEDS)
    for key, values in table.items():
        print(key, [round(v, 3) for v in values], summary(values)["median"])
    checks = {"loss_last_over_first": (0.05, 0.1), "frequency_rel_error": (0.12, 0.45),
              "phase_speed_rel_error": (0.06, 0.15)}
    for key, (median_below, every_below) in checks.items():
        values = table[key]
        assert statistics.median(values) < median_below and max(values) < every_below, (key, values)
    assert min(table["strong_channels"]) >= 1, table["strong_channels"]
