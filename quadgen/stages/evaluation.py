"""Evaluate one trained AMP policy in one simulator: the library function behind ``quadgen evaluate policy``.

Writes ``metrics.json`` (flat metrics, the policy's gait / arm / seed, the
simulator) and ``rollout.npz`` (:class:`~quadgen.metrics.rollout.Rollout`)
into an output directory. The commands sweep the ranges the policy was
trained on; the gait-fidelity reference is the footfall pattern of the gait's
*test* clips, and their states are the reference-state starts of the episodes
(``policy_eval.episodes``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import time
from pathlib import Path
from typing import Any

import torch

from quadgen.evaluation.claims import ClaimsConfig, evaluate_claims
from quadgen.evaluation.config import EpisodeConfig, StabilityConfig
from quadgen.evaluation.policy import evaluate_policy, evaluation_env_config, make_backend, rollout_policy
from quadgen.evaluation.sweep import CommandRanges, SweepConfig
from quadgen.metrics.config import IntervalConfig, StatisticsConfig
from quadgen.metrics.locomotion import LocomotionMetricsConfig, locomotion_metrics, reference_gait_pattern
from quadgen.rl.motion_library import MotionLibrary
from quadgen.sim.config import EnvConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.stages.config import QuadgenConfig
from quadgen.stages.policy import load_trained_policy
from quadgen.utils.io import atomic_write_json
from quadgen.utils.mapping import deep_merge
from quadgen.utils.schema import build_component
from quadgen.vocabulary import ARMS, CONTROL_ARMS


def sweep_config(cfg: QuadgenConfig):
    return build_component(SweepConfig, cfg.policy_eval.sweep, "policy_eval.sweep")


def claims_config(cfg: QuadgenConfig):
    return build_component(ClaimsConfig, cfg.policy_eval.claims, "policy_eval.claims")


def episode_config(cfg: QuadgenConfig) -> EpisodeConfig:
    return build_component(EpisodeConfig, cfg.policy_eval.episodes, "policy_eval.episodes")


def stability_config(cfg: QuadgenConfig) -> StabilityConfig:
    return build_component(StabilityConfig, cfg.policy_eval.stability, "policy_eval.stability")


def statistics_config(cfg: QuadgenConfig) -> StatisticsConfig:
    return build_component(IntervalConfig, cfg.policy_eval.statistics, "policy_eval.statistics").statistics()


def evaluation_env(cfg: QuadgenConfig, trained_env):
    """The policy's training environment with the ``policy_eval.env`` overrides applied."""
    values = deep_merge(json.loads(json.dumps(dataclasses.asdict(trained_env))), cfg.policy_eval.env.model_dump(mode="json"))
    return build_component(EnvConfig, values, "policy_eval.env")


def evaluate_trained_policy(cfg: QuadgenConfig, policy_dir: str | Path, sim: str, dataset, out_dir: str | Path,
                            fixed_command: tuple[float, float, float] | None = None, seconds: float | None = None,
                            episodes: int | None = None, policy_file: str | Path | None = None) -> dict[str, Any]:
    """The sweep of ``policy_eval.sweep``; or, with ``fixed_command`` (vx, vy, yaw rate), ``episodes``
    robots (default the sweep's episodes per command) holding that command for ``seconds``."""
    policy, doc, trained_env = load_trained_policy(policy_dir, policy_file)
    env_cfg = evaluation_env(cfg, trained_env)
    ranges = CommandRanges(**{k: tuple(v) for k, v in doc["command_ranges"].items()})
    started = time.perf_counter()
    test_clips = dataset.clips(doc["gait"], "test") or dataset.clips(doc["gait"], "train")
    reference = reference_gait_pattern(test_clips)
    episode_cfg = episode_config(cfg)
    # the reference-state starts: states of the gait's held-out clips, not of the policy's training data
    states = MotionLibrary(test_clips, policy_dt=env_cfg.step_dt) if episode_cfg.reference_fraction > 0 else None
    sweep = sweep_config(cfg)
    if fixed_command is not None:
        sweep = dataclasses.replace(sweep, seconds=float(seconds or sweep.seconds))
        n = int(episodes or sweep.episodes_per_command)
        metrics, rollout = _fixed_command_run(policy, doc["gait"], sim, env_cfg, sweep, fixed_command, n, reference,
                                              episode_cfg, states)
    else:
        metrics, rollout = evaluate_policy(policy, doc["gait"], sim, env_cfg, sweep,
                                           reference_pattern=reference, command_ranges=ranges, episodes=episode_cfg,
                                           reference_states=states)
    claims_cfg = claims_config(cfg)
    claims = None
    if claims_cfg.enabled and fixed_command is None:
        # the policy's seed offsets every draw: two seeds of an arm never share their episodes
        claims = evaluate_claims(policy, doc["gait"], sim, env_cfg, claims_cfg, ranges.lin_vel_x, reference,
                                 seed=sweep.seed + 1000 * int(doc["seed"]), episodes=episode_cfg,
                                 stability=stability_config(cfg), statistics=statistics_config(cfg),
                                 reference_states=states)
        metrics.update(claims["metrics"])
    rollout.meta.update({"gait": doc["gait"], "arm": doc["arm"], "seed": doc["seed"], "robot": doc["robot"],
                         "policy_dir": str(policy_dir)})
    out = Path(out_dir)
    rollout.save(out / "rollout.npz")

    # JSON has no NaN: a metric without data (no settled step, a foot that never lands) is null
    metrics = {k: (float(v) if math.isfinite(float(v)) else None) for k, v in metrics.items()}
    result = {"gait": doc["gait"], "arm": doc["arm"], "seed": doc["seed"], "simulator": sim,
              "policy_dir": str(policy_dir), "policy_file": str(policy_file or doc["export"]["torchscript"]),
              "metrics": metrics, "eval_seconds": round(time.perf_counter() - started, 3),
              "train_seconds": doc.get("train_seconds"), "expert": doc.get("expert"),
              "reference_pattern": {"duty": [_finite(x) for x in reference.duty],
                                    "phase": [_finite(x) for x in reference.phase]}}
    if claims is not None:
        clean = lambda rows: [{k: _finite(v) if isinstance(v, float) else v for k, v in r.items()} for r in rows]  # noqa: E731
        result["tracking_table"] = clean(claims["tracking"])
        result["stability_table"] = [{**clean([{k: v for k, v in r.items() if k != "tested"}])[0],
                                      "tested": clean(r["tested"])} for r in claims["stability"]]
        result["claims_seconds"] = {k: round(v, 3) for k, v in claims["seconds"].items()}
        claims["rollouts"]["tracking"].save(out / "claims_tracking.npz")
    atomic_write_json(out / "metrics.json", result)
    return result


def _fixed_command_run(policy, gait, sim, env_cfg, sweep, command, n, reference, episodes, states):
    ecfg = evaluation_env_config(env_cfg, n, sweep.seconds, episodes)
    env = LocomotionEnv(ecfg, backend=make_backend(sim, ecfg), reference=states, seed=sweep.seed)
    try:
        commands = torch.tensor([list(command)] * n, dtype=torch.float32)
        rollout = rollout_policy(env, policy, commands, sweep.seconds,
                                 meta={"simulator": sim, "gait": gait, "seed": sweep.seed, "settle_s": sweep.settle_s})
    finally:
        env.close()
    metrics = locomotion_metrics(rollout, reference, cfg=LocomotionMetricsConfig(settle_s=sweep.settle_s))
    alive = rollout.alive & (rollout.time[:, None] >= sweep.settle_s)
    metrics["mean_vx"] = float(rollout.base_lin_vel_b[..., 0][alive].mean()) if alive.any() else float("nan")
    metrics["num_episodes"] = float(n)
    return metrics, rollout


def _finite(x) -> float | None:
    return float(x) if math.isfinite(float(x)) else None


#: Metrics of the AMP comparison table, with the direction that is better.
COMPARISON_METRICS = {
    "claims_track_rmse_vx": False, "claims_track_vx_worst_rmse": False, "claims_track_vx_slope": True,
    "claims_track_vx_slope_error": False, "claims_fall_rate": False, "claims_push_threshold": True,
    "claims_friction_threshold": False, "claims_payload_threshold": True,
    "claims_footfall_similarity": True, "claims_raised_foot_contact_fraction": False,
    "track_rmse_vx": False, "track_rmse_vy": False, "track_rmse_yaw_rate": False, "survival_time_s": True,
    "fall_rate": False, "footfall_similarity": True, "torque_mean_abs": False, "power_mean_W": False,
    "joint_limit_violation_rate": False, "torque_limit_violation_rate": False,
}


UNITS = {"claims_track_rmse_vx": "m/s", "claims_track_vx_worst_rmse": "m/s", "claims_track_vx_slope": "-",
         "claims_track_vx_slope_error": "-", "claims_fall_rate": "fraction", "claims_push_threshold": "m/s",
         "claims_friction_threshold": "-", "claims_payload_threshold": "kg", "claims_footfall_similarity": "0-1",
         "claims_raised_foot_contact_fraction": "fraction",
         "track_rmse_vx": "m/s", "track_rmse_vy": "m/s", "track_rmse_yaw_rate": "rad/s", "survival_time_s": "s",
         "fall_rate": "fraction", "footfall_similarity": "0-1", "torque_mean_abs": "N m", "power_mean_W": "W",
         "joint_limit_violation_rate": "fraction of steps", "torque_limit_violation_rate": "fraction of steps"}


def comparison_rows(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Long rows (gait, simulator, metric, one value per arm, stds) of the arm comparison, averaged
    over seeds. ``mocap`` and ``generated`` are always columns; the controls (``timescaled``,
    ``lerp``) when some result has them."""
    present = {r["arm"] for r in results}
    arms = [a for a in ARMS if a not in CONTROL_ARMS or a in present]

    groups: dict[tuple[str, str, str, str], list[float]] = {}
    for r in results:
        for m in COMPARISON_METRICS:
            v = r["metrics"].get(m)
            if v is not None:
                groups.setdefault((r["gait"], r["simulator"], m, r["arm"]), []).append(float(v))
    rows = []
    keys = sorted({(g, s, m) for g, s, m, _ in groups}, key=lambda k: (k[0], k[1], list(COMPARISON_METRICS).index(k[2])))
    for gait, sim, metric in keys:
        row: dict[str, Any] = {"gait": gait, "simulator": sim, "metric": metric, "unit": UNITS[metric],
                               "higher_is_better": COMPARISON_METRICS[metric]}
        for arm in arms:
            vals = groups.get((gait, sim, metric, arm), [])
            row[arm] = statistics.fmean(vals) if vals else None
            row[f"{arm}_std"] = statistics.pstdev(vals) if len(vals) > 1 else None
            row[f"{arm}_seeds"] = len(vals)
        rows.append(row)
    return rows
