"""Learning tests of AMP on the real environment (MuJoCo, AlienGo, the arclab walk_turn expert clip),
each measured over seeds (:mod:`tests.learning.stats` holds the statistics and prints their
distributions: ``python -m tests.learning.stats --seeds 0-6 --only disc,style,ppo``).

Every threshold was set from the distribution over seeds 0-6, measured on two instruction-set paths
of one machine (an Intel Xeon with AVX-512 and AMX: native, and ATen / oneDNN / MKL forced to AVX2
with ``ATEN_CPU_CAPABILITY=avx2 ONEDNN_MAX_CPU_ISA=AVX2 MKL_ENABLE_INSTRUCTIONS=AVX2``), and sits
below the worst seed by a margin. The assertions are on the median over the test's seeds and on
every seed (or k of n) against a looser bound.
"""

import statistics

import pytest

from .stats import discriminator_separation, over_seeds, style_gain, summary, tracking_gain

pytestmark = pytest.mark.learning

#: the seeds every RL learning test runs (seed 0 is the single seed of the tests these replaced)
SEEDS = (0, 1, 2, 3, 4)


def _report(name: str, table: dict[str, list[float]]) -> None:
    for key, values in table.items():
        s = summary(values)
        print(f"{name} {key}: per seed {[round(v, 3) for v in values]} "
              f"(median {s['median']:.3f}, min {s['min']:.3f}, max {s['max']:.3f})")


def test_discriminator_separates_expert_from_random_policy_transitions(expert):
    """Random actions against expert pairs (1280 each), 200 discriminator steps on 75 %, judged on the
    rest (:func:`~tests.learning.stats.discriminator_separation`).

    Measured over seeds 0-6 (both ISA paths agree to 3 digits): expert pairs on the right side of 0:
    1.0 every seed; policy pairs 0.978-1.0 (median 0.988); style-reward gap 0.863-0.915 (median 0.880).
    Chance is 0.5 and 0 gap. Required: median share >= 0.95 and every seed >= 0.9; median gap > 0.6 and
    every seed > 0.5 (half the style reward's 0-1 range)."""
    table = over_seeds(lambda seed, _: discriminator_separation(expert, seed), SEEDS)
    _report("discriminator", table)
    for side in ("expert_right", "policy_right"):
        assert statistics.median(table[side]) >= 0.95 and min(table[side]) >= 0.9, (side, table[side])
    assert statistics.median(table["style_gap"]) > 0.6 and min(table["style_gap"]) > 0.5, table["style_gap"]


def test_short_amp_run_moves_the_policy_toward_the_expert(expert):
    """30 AMP iterations of 64 robots with the style reward alone (task and regularisation weights 0):
    the policy's transitions must come closer to the expert's. Judged by a referee no training saw: the
    squared MMD (Gaussian kernel, median-heuristic bandwidth) between 2000 of the policy's (s, s') AMP
    pairs under deterministic actions and 2000 expert pairs, trained policy over initial policy
    (:func:`~tests.learning.stats.style_gain`, :func:`~tests.learning.stats.mmd_to_expert`).

    Measured over seeds 0-6: MMD ratio 0.54-0.83 natively (median 0.70) and 0.52-0.78 on the AVX2 path
    (median 0.71), every seed a gain. Required: median below 0.85 and every seed below 0.95; a policy
    that learnt nothing scores 1.

    Not asserted: the ratio of the style reward the final discriminator gives the trained and the
    initial policy (the single-seed test this replaced asserted it above 1.5). Over seeds 0-6 it was
    1.59, 1.63, 0.98, 1.05, 0.89, 1.49, 1.19 natively and 1.56, 1.65, 1.01, 1.17, 1.08, 1.44, 1.29 on
    the AVX2 path at 30 iterations, and 1.56, 1.44, 0.44, 0.23, 0.92, 1.29, 1.03 at 80: the discriminator
    keeps moving, so its final judgement of the initial policy is no fixed yardstick."""
    table = over_seeds(lambda seed, work: style_gain(expert, seed, work, iterations=30), SEEDS)
    _report("style", table)
    ratios = table["mmd_ratio"]
    assert statistics.median(ratios) < 0.85 and max(ratios) < 0.95, ratios


def test_short_ppo_run_raises_tracking_reward_at_a_fixed_command(expert):
    """40 iterations of PPO on the task reward (task weight 1, regularisation 0.5, style 0), the command
    pinned at 0.5 m/s forward, 64 robots; initial vs trained policy with deterministic actions over 100
    steps (:func:`~tests.learning.stats.tracking_gain`).

    Measured over seeds 0-6: the tracking term exp(-4 |v_cmd - v|^2) rises 1.68-2.32x natively (median
    2.18x) and 1.69-2.44x on the AVX2 path (median 2.12x), from 0.30-0.35; the mean forward speed rises
    by 0.147-0.330 m/s (median 0.29) and 0.149-0.425 m/s (median 0.24), from -0.01 to -0.05. Standing still would score exp(-1) = 0.37 at 0 m/s. Required: median ratio > 1.6 and every
    seed > 1.3; median speed gain > 0.15 m/s and every seed > 0.07 m/s: the trained robot moves toward
    the command, it does not only stop falling over."""
    table = over_seeds(lambda seed, work: tracking_gain(expert, seed, work), SEEDS)
    _report("ppo", table)
    ratio, gain = table["track_ratio"], table["speed_gain"]
    assert statistics.median(ratio) > 1.6 and min(ratio) > 1.3, ratio
    assert statistics.median(gain) > 0.15 and min(gain) > 0.07, gain
