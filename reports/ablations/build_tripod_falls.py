"""Issue 21: where the tripod's evaluation falls come from (one policy, the claims' tracking episodes in MuJoCo).

Prints the falls and the time of each, under the cpu profile's evaluation with the given overrides, e.g.
``policy_eval.episodes.reference_fraction=0`` (every start from the standing pose) or
``policy_eval.episodes.randomization='off'`` (no friction, mass or gain draws).

    PYTHONPATH=. python reports/ablations/build_tripod_falls.py POLICY_DIR [OVERRIDE ...]
"""
import dataclasses
import sys
from pathlib import Path

import numpy as np

from quadgen.evaluation.claims import evaluate_claims
from quadgen.metrics.locomotion import reference_gait_pattern
from quadgen.rl.motion_library import MotionLibrary
from quadgen.stages.config import load_config
from quadgen.stages.data_prep import load_dataset
from quadgen.stages.evaluation import claims_config, episode_config, evaluation_env, stability_config, statistics_config
from quadgen.stages.policy import load_trained_policy


def main() -> None:
    cfg = load_config("cpu", overrides=sys.argv[2:])
    ds = load_dataset(sorted((Path(cfg.paths.run_root) / "cpu" / "dataset").glob("*/"))[-1])
    policy, doc, te = load_trained_policy(sys.argv[1])
    env_cfg = evaluation_env(cfg, te)
    clips = ds.clips(doc["gait"], "test") or ds.clips(doc["gait"], "train")
    res = evaluate_claims(policy, doc["gait"], "mujoco", env_cfg, claims_config(cfg), tuple(doc["command_ranges"]["lin_vel_x"]),
        reference_gait_pattern(clips), seed=1000*int(doc["seed"])+1, episodes=episode_config(cfg),
        stability=dataclasses.replace(stability_config(cfg), enabled=False), statistics=statistics_config(cfg),
        reference_states=MotionLibrary(clips, policy_dt=env_cfg.step_dt))
    r = res["rollouts"]["tracking"]
    alive = np.asarray(r.alive)
    t = np.asarray(r.time)
    fell = ~alive[-1]
    first_dead = [float(t[np.argmax(~alive[:, i])]) for i in np.where(fell)[0]]
    print(sys.argv[2:], "falls", int(fell.sum()), "of", fell.size, "fall times (s):", sorted(round(x, 1) for x in first_dead))


if __name__ == "__main__":
    main()
