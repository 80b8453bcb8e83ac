"""The evaluation that tests the paper's claims about AMP on generated motion (issue 13).

The paper claims that AMP trained on generated motion tracks velocity
commands better and is more stable than AMP on the sparse mocap. Two
experiments measure exactly that, in MuJoCo and PyBullet alike:

* **tracking**: ``tracking_commands`` forward speeds spread evenly over the
  gait's training range (the ends inset by ``tracking_inset`` of it), each held
  by ``episodes`` robots for ``seconds``. Per command: mean vx, vx RMSE over
  every settled step with fallen steps at vx = 0, falls; over the commands the
  least-squares slope of achieved against commanded speed (1: follows the
  command, 0: ignores it) (:func:`quadgen.metrics.locomotion.per_command_tracking`);
* **stability**: at the middle command, robots under a schedule of lateral
  pushes of a fixed velocity change (an impulse of trunk mass x ``push_delta_v``),
  on grounds of each friction in ``frictions``, and carrying ``payload_kg``
  on the trunk. Per condition: survival (fraction of episodes without a fall)
  and, for the pushes, the recovery rate and time
  (:func:`quadgen.metrics.locomotion.push_recovery`).

A fall is any ground contact of the trunk, hips or thighs, a tilt
past the limit or a trunk below the minimum height
(:data:`quadgen.evaluation.policy.FALL_PARTS`).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from quadgen.evaluation.policy import FALL_PARTS, Policy, evaluation_env_config, rollout_policy
from quadgen.metrics.rollout import ARRAY_FIELDS, Rollout
from quadgen.metrics.locomotion import (
    GaitPattern,
    LocomotionMetricsConfig,
    locomotion_metrics,
    per_command_tracking,
    push_recovery,
)
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.registry import make_backend
from quadgen.evaluation.config import (  # noqa: F401 (moved to quadgen.evaluation.config; importable from here too)
    ClaimsConfig,
)


def tracking_commands(cfg: ClaimsConfig, vx_range: tuple[float, float]) -> list[float]:
    """The commanded forward speeds: evenly spaced over the inset range."""
    lo, hi = vx_range
    inset = cfg.tracking_inset * (hi - lo)
    return [round(float(v), 4) for v in np.linspace(lo + inset, hi - inset, cfg.tracking_commands)]


def push_schedule(cfg: ClaimsConfig, dt: float) -> list[int]:
    """Step indices before which the pushes act (none within the last recovery window)."""
    times = np.arange(cfg.push_first_s, cfg.seconds - cfg.recovery_window_s + 1e-9, cfg.push_interval_s)
    return [int(round(t / dt)) for t in times]


def _subset(rollout: Rollout, episodes: np.ndarray) -> Rollout:
    arrays = {k: getattr(rollout, k)[:, episodes] for k in ARRAY_FIELDS if k != "time"}
    return Rollout(time=rollout.time, meta=dict(rollout.meta), **arrays)


def _run(policy, sim, env_cfg, commands: torch.Tensor, seconds: float, seed: int, meta: dict,
         on_reset=None, pushes=None) -> Rollout:
    ecfg = evaluation_env_config(env_cfg, commands.shape[0], seconds, FALL_PARTS)
    env = LocomotionEnv(ecfg, backend=make_backend(sim, ecfg), seed=seed)
    try:
        return rollout_policy(env, policy, commands, seconds, meta=meta, on_reset=on_reset, pushes=pushes)
    finally:
        env.close()


def evaluate_claims(policy: Policy, gait: str, sim: str, env_cfg, cfg: ClaimsConfig, vx_range: tuple[float, float],
                    reference: GaitPattern | None = None, seed: int = 0) -> dict:
    """Both experiments for one policy in one simulator.

    Returns ``{"metrics": flat floats, "tracking": per-command rows, "stability": per-condition rows}``.
    """
    meta = {"simulator": sim, "gait": gait, "seed": seed, "settle_s": cfg.settle_s}
    mcfg = LocomotionMetricsConfig(settle_s=cfg.settle_s)
    k = cfg.episodes
    speeds = tracking_commands(cfg, vx_range)
    cmds = torch.tensor([[v, 0.0, 0.0] for v in speeds for _ in range(k)], dtype=torch.float32)
    track = _run(policy, sim, env_cfg, cmds, cfg.seconds, seed, meta)
    tracking_rows = per_command_tracking(track, cfg.settle_s)
    base = locomotion_metrics(track, reference, cfg=mcfg)
    metrics = {f"claims_{name}": base[name] for name in
               ("track_rmse_vx_all", "track_vx_slope", "track_vx_max_gap", "fall_rate", "footfall_similarity",
                "raised_foot_contact_fraction") if name in base}
    metrics["claims_track_vx_slope_error"] = abs(1.0 - base["track_vx_slope"])

    # stability: [push] + frictions + [payload], k robots each, at the middle command
    conditions = ["push"] + [f"friction_{f:g}" for f in cfg.frictions] + ["payload"]
    n = len(conditions) * k
    middle = speeds[len(speeds) // 2]
    group = np.repeat(np.arange(len(conditions)), k)
    pushed = torch.as_tensor(np.nonzero(group == 0)[0])
    friction = torch.ones(n)
    for i, f in enumerate(cfg.frictions):
        friction[torch.as_tensor(group == i + 1)] = f
    payload = torch.zeros(n)
    payload[torch.as_tensor(group == len(conditions) - 1)] = cfg.payload_kg

    def setup(env) -> None:
        ids = torch.arange(n)
        env.backend.set_friction(ids, friction)
        env.backend.set_added_base_mass(ids, payload)

    dt = float(env_cfg.step_dt)
    steps = push_schedule(cfg, dt)
    side = torch.tensor([0.0, cfg.push_delta_v, 0.0])
    # alternate left and right so that pushes do not add up to a drift
    pushes = {s: (pushed, (side * (1 if j % 2 == 0 else -1)).expand(pushed.numel(), 3).clone())
              for j, s in enumerate(steps)}
    stab = _run(policy, sim, env_cfg, torch.tensor([[middle, 0.0, 0.0]] * n), cfg.seconds, seed + 1,
                {**meta, "conditions": conditions}, on_reset=setup, pushes=pushes)
    stability_rows = []
    for i, name in enumerate(conditions):
        part = _subset(stab, np.nonzero(group == i)[0])
        row = {"condition": name, "command_vx": middle, "episodes": float(k),
               "survival": float(part.alive[-1].mean())}
        if name == "push":
            row.update(push_recovery(part, steps, cfg.recovery_window_s, cfg.recovery_tolerance))
        stability_rows.append(row)
    survival = {r["condition"]: r["survival"] for r in stability_rows}
    metrics["claims_push_survival"] = survival["push"]
    metrics["claims_push_recovery_rate"] = stability_rows[0]["push_recovery_rate"]
    metrics["claims_friction_survival"] = float(np.mean([survival[c] for c in conditions[1:-1]]))
    metrics["claims_payload_survival"] = survival["payload"]
    metrics = {key: float(v) for key, v in metrics.items() if v is not None and math.isfinite(float(v))}
    return {"metrics": metrics, "tracking": tracking_rows, "stability": stability_rows,
            "rollouts": {"tracking": track, "stability": stab}}
