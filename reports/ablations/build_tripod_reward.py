"""Issue 21: does a sharper, heavier tracking reward make the tripod (and the gallop) follow its command?

The first cpu unit's tripod stood on three legs under every walk command: a robot that stands under a
0.5 m/s command still earns exp(-0.5^2 / 0.25) = 0.37 of the vx term at the default kernel, and the task
terms weigh 0.3 of the reward (AMP for hardware's lerp). This script screens policies trained with other
``amp.env.rewards`` (``tracking_sigma``, ``task_lerp``) on the claims' tracking experiment, exactly as the
AMP report runs it (``policy_eval.claims``: 10 randomised episodes per command, 20 s, settled living steps),
without the stability searches, in MuJoCo and PyBullet. It reads each policy's reward settings and its
MLflow run id from its own ``policy.json`` and MLflow store, so the table cannot be mislabelled.

    PYTHONPATH=. python reports/ablations/build_tripod_reward.py OUT_NAME POLICY_DIR [POLICY_DIR ...]

writes ``reports/ablations/OUT_NAME.{md,json}`` (``--out-dir`` elsewhere); ``--set`` overrides the cpu
profile's evaluation, e.g. ``policy_eval.episodes.reference_fraction=0``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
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
from quadgen.utils.io import atomic_write_json, atomic_write_text
from tasks.training import RUN_MARKER

HERE = Path(__file__).resolve().parent


def claims_tracking(cfg, policy, doc, trained_env, dataset, sim: str) -> dict:
    """The claims' tracking experiment of one policy in ``sim``, as the AMP report runs it, without the
    stability searches (``evaluate_claims``'s result: ``tracking`` rows, ``metrics``, ``rollouts``)."""
    env_cfg = evaluation_env(cfg, trained_env)
    test_clips = dataset.clips(doc["gait"], "test") or dataset.clips(doc["gait"], "train")
    return evaluate_claims(policy, doc["gait"], sim, env_cfg, claims_config(cfg), tuple(doc["command_ranges"]["lin_vel_x"]),
                           reference_gait_pattern(test_clips), seed=1000 * int(doc["seed"]) + 1,
                           episodes=episode_config(cfg), stability=dataclasses.replace(stability_config(cfg), enabled=False),
                           statistics=statistics_config(cfg),
                           reference_states=MotionLibrary(test_clips, policy_dt=env_cfg.step_dt))


def latest_dataset(cfg):
    return load_dataset(sorted((Path(cfg.paths.run_root) / "cpu" / "dataset").glob("*/"))[-1])


def screen(cfg, policy_dir: Path, dataset, sims: list[str]) -> dict:
    policy, doc, trained_env = load_trained_policy(policy_dir)
    out = {"policy_dir": str(policy_dir), "gait": doc["gait"], "arm": doc["arm"], "seed": doc["seed"],
           "rewards": {k: doc["env"]["rewards"][k] for k in ("tracking_sigma", "task_lerp")},
           "command_range": doc["command_ranges"]["lin_vel_x"], "iterations": doc["iterations_done"],
           "train_seconds": doc.get("train_seconds"), "mlflow_run_id": run_id_of(policy_dir), "sims": {}}
    for sim in sims:
        res = claims_tracking(cfg, policy, doc, trained_env, dataset, sim)
        out["sims"][sim] = {"tracking": res["tracking"], "metrics": res["metrics"]}
    return out


def run_id_of(policy_dir: Path) -> str | None:
    """The MLflow run that trained the policy (the stage's marker in its directory)."""
    marker = Path(policy_dir) / RUN_MARKER
    return json.loads(marker.read_text())["run_id"] if marker.is_file() else None


def render(rows: list[dict], commit: str, overrides: list[str], config_hash: str) -> str:
    lines = ["# Tracking reward screen (issue 21)", "",
             f"Claims tracking experiment of the cpu profile (10 randomised episodes per command, 20 s, settled living "
             f"steps), no stability searches. Script commit {commit}. One training per row: a screen, not a verdict.",
             f"Evaluation overrides: {', '.join(f'`{o}`' for o in overrides) or 'none'}. Config hash {config_hash}.",
             "Mocap arm only, and no generated arm or time-scaled control: the rows compare reward settings, not "
             "data arms. No interval: 10 episodes of one training per command, a description, not a verdict.", "",
             "| gait | arm | seed | tracking_sigma | task_lerp | sim | command vx | mean vx - command | vx RMSE | falls "
             "| raised-foot contact | footfall similarity | MLflow run |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for sim, s in r["sims"].items():
            m = s["metrics"]
            for i, t in enumerate(s["tracking"]):
                extra = (f"{m.get('claims_raised_foot_contact_fraction', float('nan')):.3f}",
                         f"{m.get('claims_footfall_similarity', float('nan')):.2f}") if i == 0 else ("", "")
                lines.append(f"| {r['gait']} | {r['arm']} | {r['seed']} | {r['rewards']['tracking_sigma']} | "
                             f"{r['rewards']['task_lerp']} | {sim} | {t['command_vx']:.2f} | "
                             f"{t['mean_vx'] - t['command_vx']:+.3f} | {t['rmse_vx']:.3f} | "
                             f"{int(t['falls'])} of {int(t['episodes'])} | {extra[0]} | {extra[1]} | "
                             f"{r['mlflow_run_id'] or '-'} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("out_name", help="a file name without folders: OUT_DIR/OUT_NAME.{md,json}")
    parser.add_argument("policy_dirs", nargs="+", type=Path)
    parser.add_argument("--sims", default="mujoco,pybullet")
    parser.add_argument("--out-dir", type=Path, default=HERE)
    parser.add_argument("--set", action="append", default=[], help="a cpu-profile override, e.g. of policy_eval")
    args = parser.parse_args()
    if Path(args.out_name).name != args.out_name:
        parser.error(f"out_name {args.out_name!r}: a plain name; the folder is --out-dir")
    cfg = load_config("cpu", overrides=args.set)
    dataset = latest_dataset(cfg)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    rows = []
    for d in args.policy_dirs:
        print(f"screening {d}", file=sys.stderr, flush=True)
        rows.append(screen(cfg, d, dataset, args.sims.split(",")))
    clean = lambda x: None if isinstance(x, float) and not np.isfinite(x) else x  # noqa: E731
    atomic_write_json(args.out_dir / f"{args.out_name}.json", {"commit": commit, "config_hash": cfg.section_hash(), "overrides": args.set, "rows": [
        {**r, "sims": {s: {"tracking": [{k: clean(v) for k, v in t.items()} for t in v["tracking"]],
                           "metrics": {k: clean(v) for k, v in v["metrics"].items()}} for s, v in r["sims"].items()}}
        for r in rows]})
    atomic_write_text(args.out_dir / f"{args.out_name}.md", render(rows, commit, args.set, cfg.section_hash()))


if __name__ == "__main__":
    main()
