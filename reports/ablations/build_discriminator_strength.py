"""Issue 21's discriminator A/B: the cpu profile's AMP policy of one gait trained with each recipe.

``shared`` is AMP for hardware's (the discriminator in PPO's Adam at 1e-3 with the adaptive schedule,
one step per PPO mini-batch on a mini-batch's size of pairs: 4 steps of 1536 pairs at the cpu
profile's 128 robots x 24 steps and 2 x 2 mini-batches); ``separate`` is the earlier cpu recipe (its
own Adam at 1e-4, 2 steps of 768 pairs). Same seed, same data, same environment, same iterations.
Each run goes through :func:`quadgen.stages.policy.train_policy` (the stage's own code) with an
:class:`~quadgen.rl.mlflow_writer.MlflowLogWriter` into a local MLflow store, then is judged by:

* tracking: MuJoCo, randomisation off, ``--episodes`` robots per command at the 3 claim commands of
  the trained range for ``--seconds`` (mean vx, falls; :func:`quadgen.metrics.locomotion.per_command_tracking`);
* separation: the per-iteration discriminator figures of the last 50 iterations (mean expert and
  policy logits, accuracy, style reward), and a referee no training saw, the squared MMD between
  the deterministic policy's (s, s') pairs and expert pairs (``tests.learning.stats.mmd_to_expert``).

    PYTHONPATH=. OMP_NUM_THREADS=1 nice -n 5 python reports/ablations/build_discriminator_strength.py \\
        --gait trotting --iterations 300 --out /tmp/disc_ab
    # seconds per iteration only, the recipes alternating in blocks of 15 iterations:
    ... build_discriminator_strength.py --timing 15 --blocks 2 --out /tmp/disc_timing
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import mlflow
import torch

from quadgen.evaluation.claims import tracking_commands
from quadgen.evaluation.config import ClaimsConfig
from quadgen.evaluation.policy import FALL_PARTS, evaluation_env_config, rollout_policy
from quadgen.metrics.locomotion import per_command_tracking
from quadgen.rl.mlflow_writer import MlflowLogWriter
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.registry import make_backend
from quadgen.stages import data_prep
from quadgen.stages.config import load_config
from quadgen.stages.policy import PolicyJob, load_trained_policy, motion_library, train_policy

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.learning.stats import mmd_to_expert  # noqa: E402

RECIPES = {
    "shared": [],  # the cpu profile as committed
    "separate": ["amp.algorithm.amp.optimizer=separate", "amp.algorithm.amp.num_updates=2",
                 "amp.algorithm.amp.batch_size=768"],
}


def cpu_dataset(cfg):
    from quadgen.data.dataset_build import build_dataset
    from quadgen.data.formats.dog_keypoints import read_dog_keypoints
    from quadgen.data.retarget import retarget_take

    rcfg = data_prep.retarget_config(cfg)
    clips = [retarget_take(read_dog_keypoints(p), cfg.data.robot, rcfg)[0] for p in data_prep.take_files(cfg)]
    return build_dataset(clips + data_prep.load_robot_clips(cfg), data_prep.dataset_config(cfg))


def judge(policy_dir: Path, dataset, cfg, gait: str, episodes: int, seconds: float) -> dict:
    policy, doc, ecfg = load_trained_policy(policy_dir)
    speeds = tracking_commands(ClaimsConfig(), tuple(doc["command_ranges"]["lin_vel_x"]))
    cmds = torch.tensor([[v, 0.0, 0.0] for v in speeds for _ in range(episodes)], dtype=torch.float32)
    env_cfg = evaluation_env_config(ecfg, cmds.shape[0], seconds, FALL_PARTS)
    env = LocomotionEnv(env_cfg, backend=make_backend("mujoco", env_cfg), seed=0)
    s = []
    try:
        def recording_policy(obs):
            s.append(env.get_amp_observations().clone())
            return policy(obs)

        rollout = rollout_policy(env, recording_policy, cmds, seconds, meta={"simulator": "mujoco", "gait": gait})
    finally:
        env.close()
    # s' of step k is the state after it, which is s of step k + 1 (no resets: auto_reset is off)
    pairs = (torch.cat(s[:-1]), torch.cat(s[1:]))
    library, _ = motion_library(dataset, PolicyJob(gait, "mocap", 0), None, ecfg.step_dt, amp=cfg.amp)
    rows = per_command_tracking(rollout, 2.0)
    return {"tracking": rows, "mmd_to_expert": mmd_to_expert(pairs, library, 0),
            "worst_vx_gap": max(abs(r["mean_vx_all"] - r["command_vx"]) for r in rows),
            "falls": sum(r["falls"] for r in rows), "command_ranges": doc["command_ranges"]}


def timing(gait: str, iterations: int, blocks: int, out: Path) -> dict:
    """Seconds per iteration of each recipe in alternating blocks of ``iterations`` fresh iterations in
    one process: wall-clock medians of rsl-rl's rollout and update times, and the process's CPU seconds
    per iteration (one thread), which the other work on a shared machine does not inflate."""
    from quadgen.rl.runner import MemoryLogWriter, make_runner, train
    from quadgen.stages.policy import env_config, expert_commands, train_config

    base_cfg = load_config("cpu")
    dataset = cpu_dataset(base_cfg)
    times: dict[str, dict[str, list[float]]] = {r: {"collection": [], "learning": [], "cpu": []} for r in RECIPES}
    for block in range(blocks):
        for recipe in RECIPES:
            cfg = load_config("cpu", overrides=RECIPES[recipe])
            base = env_config(cfg.amp)
            library, _ = motion_library(dataset, PolicyJob(gait, "mocap", 0), None, base.step_dt, amp=cfg.amp)
            c = expert_commands(library, cfg.amp.command_margin, base.commands)
            ecfg = env_config(cfg.amp, c["lin_vel_x"], curriculum_start=c["curriculum_start"], yaw_rate=c["yaw_rate"])
            env = LocomotionEnv(ecfg, backend=make_backend("mujoco", ecfg), reference=library, seed=0)
            try:
                rcfg = train_config(cfg.amp, 0)
                rcfg.console = "none"
                writer = MemoryLogWriter()
                runner = make_runner(env, library, rcfg, out / f"timing-{recipe}-{block}", writer=writer)
                cpu_start = time.process_time()
                train(runner, iterations, init_at_random_ep_len=True)
                times[recipe]["cpu"].append((time.process_time() - cpu_start) / iterations)
            finally:
                env.close()
            times[recipe]["collection"] += [v for _, v in writer.history["Perf/collection_time"]]
            times[recipe]["learning"] += [v for _, v in writer.history["Perf/learning_time"]]
    return {r: {"wall_collection_s": round(statistics.median(t["collection"]), 3),
                "wall_update_s": round(statistics.median(t["learning"]), 3),
                "cpu_s_per_iteration": [round(v, 3) for v in t["cpu"]], "iterations": len(t["learning"])}
            for r, t in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--gait", default="trotting")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--iterations", type=int, default=250)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--recipes", default="separate,shared")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--timing", type=int, default=0, help="only time: iterations per block (alternating recipes)")
    ap.add_argument("--blocks", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.timing:
        result = timing(args.gait, args.timing, args.blocks, args.out)
        print(json.dumps(result, indent=1))
        (args.out / "timing.json").write_text(json.dumps(result, indent=1))
        return
    mlflow.set_tracking_uri(f"sqlite:///{args.out / 'mlflow.db'}")
    experiment = mlflow.set_experiment("discriminator_strength")
    dataset = None
    results = {}
    for recipe in args.recipes.split(","):
        cfg = load_config("cpu", overrides=[f"amp.iterations={args.iterations}", *RECIPES[recipe]])
        dataset = dataset or cpu_dataset(cfg)
        job = PolicyJob(args.gait, "mocap", args.seed)
        work = args.out / recipe
        with mlflow.start_run(run_name=f"{recipe}-{job.name}", experiment_id=experiment.experiment_id) as run:
            writer = MlflowLogWriter(run_id=run.info.run_id, prefix="rl")
            start = time.time()
            doc = train_policy(job, dataset, cfg.amp, work, writer=writer)
            writer.stop()
            seconds = time.time() - start
        history = json.loads((work / "history.json").read_text())
        last = {tag.split("/")[-1]: statistics.fmean(v for _, v in history[tag][-50:])
                for tag in history if tag.startswith("Loss/amp_")}
        results[recipe] = {"run_id": run.info.run_id, "overrides": RECIPES[recipe],
                           "train_seconds": round(seconds, 1),
                           "seconds_per_iteration": round(doc["train_seconds"] / max(doc["iterations_done"], 1), 3),
                           "last50": last, **judge(work, dataset, cfg, args.gait, args.episodes, args.seconds)}
        print(json.dumps({recipe: results[recipe]}, indent=1, default=float), flush=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    main()
