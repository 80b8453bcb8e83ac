"""Issue 21: where the tripod's evaluation falls come from (one policy, the claims' tracking episodes in MuJoCo).

Prints the falls and the time of each, under the cpu profile's evaluation with the given overrides, e.g.
``policy_eval.episodes.reference_fraction=0`` (every start from the standing pose) or
``policy_eval.episodes.randomization='off'`` (no friction, mass or gain draws).

    PYTHONPATH=. python reports/ablations/build_tripod_falls.py POLICY_DIR [OVERRIDE ...]
"""

from __future__ import annotations

import sys

import numpy as np

from quadgen.stages.config import load_config
from quadgen.stages.policy import load_trained_policy
from reports.ablations.build_tripod_reward import claims_tracking, latest_dataset


def main() -> None:
    cfg = load_config("cpu", overrides=sys.argv[2:])
    policy, doc, trained_env = load_trained_policy(sys.argv[1])
    rollout = claims_tracking(cfg, policy, doc, trained_env, latest_dataset(cfg), "mujoco")["rollouts"]["tracking"]
    alive, t = np.asarray(rollout.alive), np.asarray(rollout.time)
    fell = np.where(~alive[-1])[0]
    times = sorted(round(float(t[np.argmax(~alive[:, i])]), 1) for i in fell)
    print(sys.argv[2:], "falls", fell.size, "of", alive.shape[1], "fall times (s):", times,
          "config hash", cfg.section_hash())


if __name__ == "__main__":
    main()
