"""Learning test of the AMP for hardware discriminator recipe (``amp.optimizer: shared``, issue 21): in a
short AMP run on the real environment the discriminator keeps telling the expert's transitions from the
policy's. It fails if the shared optimiser stops stepping the discriminator (its logits then stay at
their initial values, near 0 for both) or if its separation collapses.

Print the distribution: ``python -m tests.rl.test_disc_separation_learning 0-6`` from the repository root.
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

import pytest

from tests.learning.stats import learning_env, over_seeds, small_rl, summary, walk_turn_expert

from quadgen.rl.runner import MemoryLogWriter, make_runner, train
from quadgen.sim.config import RewardConfig

pytestmark = pytest.mark.learning

#: three seeds: each run costs about 2 minutes of a loaded 2-core machine, and the spread is narrow
SEEDS = (0, 1, 2)
ITERATIONS = 20
# thresholds: below the worst of seeds 0-6 by a margin (the docstring's distribution)
GAP_MEDIAN, GAP_EVERY = 1.2, 1.0
ACCURACY_MEDIAN, ACCURACY_EVERY = 0.95, 0.9


def shared_recipe_separation(expert, seed: int, work: Path, iterations: int = ITERATIONS) -> dict[str, float]:
    """``iterations`` AMP iterations (the default reward balance, 64 robots, the learning tests' small
    networks) with the shared recipe; the discriminator's per-iteration figures averaged over the last 5
    iterations: the logit gap (mean expert logit - mean policy logit) and its accuracy."""
    cfg = small_rl(iterations, seed)
    cfg.amp.optimizer, cfg.amp.batch_size = "shared", None
    writer = MemoryLogWriter()
    runner = make_runner(learning_env(expert, RewardConfig(), seed), expert, cfg, log_dir=work, writer=writer)
    train(runner, iterations=iterations)

    def last(tag: str) -> float:
        return statistics.fmean(v for _, v in writer.history[f"Loss/{tag}"][-5:])

    return {"logit_gap": last("amp_expert_d") - last("amp_policy_d"), "accuracy": last("amp_disc_accuracy"),
            "expert_d": last("amp_expert_d"), "policy_d": last("amp_policy_d")}


@pytest.fixture(scope="module")
def expert(mocap_dir):
    return walk_turn_expert(mocap_dir)


def test_shared_recipe_keeps_expert_and_policy_apart(expert):
    """Measured over seeds 0-6 (native path, AVX-512): logit gap 1.673-1.785 (median 1.766), accuracy
    0.993-0.998 (median 0.996); mean expert logit 0.79-0.86, mean policy logit -0.95 to -0.88. A
    discriminator that cannot tell them apart has gap 0 and accuracy 0.5, and an untrained one starts
    near both. Required: median gap > 1.2 and every seed > 1.0; median accuracy > 0.95 and every seed
    > 0.9."""
    table = over_seeds(lambda seed, work: shared_recipe_separation(expert, seed, work), SEEDS)
    for key, values in table.items():
        s = summary(values)
        print(f"shared recipe {key}: per seed {[round(v, 3) for v in values]} (median {s['median']:.3f})")
    gap, accuracy = table["logit_gap"], table["accuracy"]
    assert statistics.median(gap) > GAP_MEDIAN and min(gap) > GAP_EVERY, gap
    assert statistics.median(accuracy) > ACCURACY_MEDIAN and min(accuracy) > ACCURACY_EVERY, accuracy



if __name__ == "__main__":
    from tests.conftest import _data_dir

    lo, hi = (int(x) for x in (sys.argv[1] if len(sys.argv) > 1 else "0-6").split("-"))
    lib = walk_turn_expert(_data_dir())
    table = over_seeds(lambda seed, work: shared_recipe_separation(lib, seed, work), range(lo, hi + 1))
    for key, values in table.items():
        print(key, [round(v, 3) for v in values], summary(values))
