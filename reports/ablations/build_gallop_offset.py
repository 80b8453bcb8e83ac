"""Issue 21, item 5: is gallop's constant speed offset a shift between training and evaluation?

The decisive experiment the issue names first: evaluate one trained policy (a) as the evaluation
does (no randomisation, friction 1.0), (b) under the training randomisation (trunk mass, PD gains,
pushes on; friction spread over the training range on a grid, so each robot's friction is known),
(c) with only the friction changed (the same grid, nothing else randomised). Mean forward speed
over living, settled steps, per command and per friction bin, in MuJoCo (where it trained).

If the offset comes from the shift, (b) tracks better than (a) and the offset depends on friction.
If (b) shows the same offset, the shift is ruled out and the cause is in the policy or its reward.

    PYTHONPATH=. python reports/ablations/build_gallop_offset.py POLICY_DIR OUT_DIR [--robots 32]
"""

from __future__ import annotations

import argparse
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from quadgen.evaluation.claims import tracking_commands
from quadgen.evaluation.policy import evaluation_env_config, rollout_policy
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.registry import make_backend
from quadgen.stages.evaluation import claims_config, evaluation_env
from quadgen.stages.config import load_config
from quadgen.stages.policy import load_trained_policy
from quadgen.utils.io import atomic_write_json, atomic_write_text

SECONDS = 20.0
SETTLE_S = 5.0
FRICTION_BINS = np.array([0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75])


def run_condition(policy, env_cfg, commands: list[float], robots: int, condition: str, seed: int):
    """Per robot: (command, friction, mean vx over living settled steps, fell)."""
    n = robots * len(commands)
    ecfg = evaluation_env_config(env_cfg, n, SECONDS)
    frictions = torch.tensor(np.resize(FRICTION_BINS, n), dtype=torch.float32)
    if condition == "evaluation":
        frictions = torch.ones(n)
    elif condition == "training_randomisation":
        ecfg = replace(ecfg, randomization=replace(env_cfg.randomization, enabled=True, randomize_friction=False))
    cmd = torch.zeros(n, 3)
    cmd[:, 0] = torch.tensor(commands).repeat_interleave(robots)
    env = LocomotionEnv(ecfg, backend=make_backend("mujoco", ecfg), seed=seed)
    try:
        rollout = rollout_policy(env, policy, cmd, SECONDS,
                                 on_reset=lambda e: e.backend.set_friction(torch.arange(n), frictions))
    finally:
        env.close()
    settled = rollout.alive & (rollout.time[:, None] >= SETTLE_S)
    vx = np.where(settled, rollout.base_lin_vel_b[..., 0], np.nan)
    mean_vx = np.nanmean(vx, axis=0)
    return cmd[:, 0].numpy(), frictions.numpy(), mean_vx, ~rollout.alive[-1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("policy_dir")
    parser.add_argument("out_dir")
    parser.add_argument("--robots", type=int, default=28, help="robots per command (a multiple of 7 bins)")
    parser.add_argument("--profile", default="cpu")
    args = parser.parse_args()
    cfg = load_config(args.profile)
    policy, doc, trained_env = load_trained_policy(args.policy_dir)
    env_cfg = evaluation_env(cfg, trained_env)
    commands = tracking_commands(claims_config(cfg), tuple(doc["command_ranges"]["lin_vel_x"]))
    rows = []
    for condition in ("evaluation", "training_randomisation", "friction_only"):
        c, f, v, fell = run_condition(policy, env_cfg, commands, args.robots, condition, seed=7)
        for ci, fi, vi, di in zip(c, f, v, fell):
            rows.append({"condition": condition, "command": round(float(ci), 4), "friction": float(fi),
                         "mean_vx": float(vi) if np.isfinite(vi) else None, "fell": bool(di)})
    out = Path(args.out_dir)
    atomic_write_json(out / "gallop_offset.json", {"policy_dir": args.policy_dir, "policy": doc.get("mlflow_run_id"),
                                                   "commands": commands, "rows": rows})
    atomic_write_text(out / "gallop_offset.md", render(rows, commands, doc, args))


def render(rows, commands, doc, args) -> str:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    lines = ["# Gallop's speed offset: training randomisation on vs off (issue 21, item 5)", "",
             f"Policy: gait {doc['gait']}, arm {doc['arm']}, seed {doc['seed']} (`{args.policy_dir}`), "
             f"trained vx range {doc['command_ranges']['lin_vel_x']}. MuJoCo, {SECONDS:.0f} s, mean forward speed "
             f"over living steps after {SETTLE_S:.0f} s, {args.robots} robots per command "
             f"(the friction grid {FRICTION_BINS.tolist()} repeated). Script commit {commit}.", "",
             "Mean vx minus the command (m/s):", "",
             "| condition | " + " | ".join(f"command {c:.2f}" for c in commands) + " |",
             "|---|" + "---|" * len(commands)]
    for cond in ("evaluation", "training_randomisation", "friction_only"):
        lines.append(f"| {cond} | " + " | ".join(_offset(rows, cond, c) for c in commands) + " |")
    lines += ["", "Per friction (mean vx minus command; falls in brackets):", "",
              "| condition | friction | " + " | ".join(f"command {c:.2f}" for c in commands) + " |",
              "|---|---|" + "---|" * len(commands)]
    for cond in ("training_randomisation", "friction_only"):
        for fr in FRICTION_BINS:
            lines.append(f"| {cond} | {fr:.2f} | " + " | ".join(
                _offset(rows, cond, c, fr) for c in commands) + " |")
    return "\n".join(lines) + "\n"


def _offset(rows, cond, cmd, fr=None) -> str:
    sel = [r for r in rows if r["condition"] == cond and abs(r["command"] - cmd) < 1e-4
           and (fr is None or abs(r["friction"] - fr) < 1e-6)]
    vals = [r["mean_vx"] - cmd for r in sel if r["mean_vx"] is not None]
    falls = sum(r["fell"] for r in sel)
    text = f"{np.mean(vals):+.3f} ± {np.std(vals, ddof=1) if len(vals) > 1 else 0:.3f}" if vals else "-"
    return text + (f" ({falls} fell)" if falls else "")


if __name__ == "__main__":
    main()
