"""The evaluation that tests the paper's claims about AMP on generated motion (issues 13 and 22).

The paper claims that AMP trained on generated motion tracks velocity
commands better and is more stable than AMP on the sparse mocap. Two
experiments measure exactly that, in MuJoCo and PyBullet alike, every episode
with its own start and world (:class:`~quadgen.evaluation.config.EpisodeConfig`):

* **tracking**: ``tracking_commands`` forward speeds spread evenly over the
  gait's training range (the ends inset by ``tracking_inset`` of it), each held
  by ``episodes`` robots for ``seconds``. Per command: mean vx and the project's
  one tracking metric, the vx RMSE over living settled steps; falls as their own
  number with a Wilson interval; over the commands the least-squares slope of
  achieved against commanded speed (1: follows the command, 0: ignores it)
  (:func:`quadgen.metrics.locomotion.per_command_tracking`);
* **stability as thresholds**: at the middle command, the largest lateral push
  the policy survives, the lowest friction it walks on and the heaviest payload
  it carries, each searched with ``trials_per_level`` trials per tested level
  (:func:`quadgen.metrics.thresholds.find_threshold`), a trial succeeding when
  the robot is back in its own gait at the end, whatever its speed
  (:func:`quadgen.metrics.locomotion.back_in_gait`).

A fall is any ground contact of the trunk, hips or thighs, a tilt
past the limit or a trunk below the minimum height
(:data:`quadgen.evaluation.policy.FALL_PARTS`).
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from quadgen.evaluation.config import (  # noqa: F401 (moved to quadgen.evaluation.config; importable from here too)
    PERTURBATIONS,
    ClaimsConfig,
    EpisodeConfig,
    StabilityConfig,
)
from quadgen.evaluation.policy import FALL_PARTS, Policy, evaluation_env_config, rollout_policy
from quadgen.metrics.config import StatisticsConfig
from quadgen.metrics.locomotion import (
    GaitPattern,
    LocomotionMetricsConfig,
    back_in_gait,
    gait_pattern,
    locomotion_metrics,
    per_command_tracking,
    smooth_rollout_contacts,
    valid_mask,
)
from quadgen.metrics.rollout import Rollout
from quadgen.metrics.thresholds import ThresholdResult, find_threshold
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.registry import make_backend


def tracking_commands(cfg: ClaimsConfig, vx_range: tuple[float, float]) -> list[float]:
    """The commanded forward speeds: evenly spaced over the inset range."""
    lo, hi = vx_range
    inset = cfg.tracking_inset * (hi - lo)
    return [round(float(v), 4) for v in np.linspace(lo + inset, hi - inset, cfg.tracking_commands)]


def _env(sim, env_cfg, n: int, seconds: float, episodes: EpisodeConfig, seed: int, reference_states):
    ecfg = evaluation_env_config(env_cfg, n, seconds, episodes, FALL_PARTS)
    return LocomotionEnv(ecfg, backend=make_backend(sim, ecfg), reference=reference_states, seed=seed)


def own_gait(rollout: Rollout, command_vx: float, settle_s: float, smooth_s: float = 0.05) -> GaitPattern:
    """The footfall pattern a policy walks unperturbed at ``command_vx``: its tracking episodes of that
    command, living settled steps (the reference a stability trial's gait is judged against)."""
    members = np.isclose(np.asarray(rollout.command)[0, :, 0], command_vx, atol=1e-6)
    contacts = smooth_rollout_contacts(rollout.foot_contact, rollout.policy_dt, smooth_s)[:, members]
    return gait_pattern(contacts, valid_mask(rollout, settle_s)[:, members], rollout.policy_dt)


def stability_thresholds(policy: Policy, sim: str, env_cfg, cfg: StabilityConfig, command_vx: float,
                         gait: GaitPattern | None, episodes: EpisodeConfig | None = None,
                         statistics: StatisticsConfig | None = None, seed: int = 0,
                         reference_states=None) -> dict[str, ThresholdResult]:
    """Per perturbation of :data:`PERTURBATIONS`, the threshold search at ``command_vx``.

    One env of ``cfg.trials_per_level`` robots per perturbation, reset for every tested level (so
    each trial draws a new start and world); the robots hold ``command_vx``; the pushes alternate
    left and right across robots (no drift of the batch's mean). ``gait``: the policy's own
    unperturbed pattern (:func:`own_gait`; None: only falls and height are judged)."""
    episodes = EpisodeConfig() if episodes is None else episodes
    stats = StatisticsConfig() if statistics is None else statistics
    n = cfg.trials_per_level
    push_step = int(round(cfg.push_at_s / float(env_cfg.step_dt)))
    side = torch.where(torch.arange(n) % 2 == 0, 1.0, -1.0)
    out = {}
    for index, (name, (_, higher_is_harder)) in enumerate(PERTURBATIONS.items()):
        env = _env(sim, env_cfg, n, cfg.seconds, episodes, seed + 101 * (index + 1), reference_states)
        commands = torch.tensor([[command_vx, 0.0, 0.0]] * n)

        def trials(level: float, count: int, rng, name=name, env=env, commands=commands) -> int:
            ids = torch.arange(count)
            pushes, on_reset = None, None
            if name == "push":
                pushes = {push_step: (ids, torch.stack([torch.zeros(count), level * side, torch.zeros(count)], -1))}
            elif name == "friction":
                def on_reset(e, level=level):
                    e.backend.set_friction(ids, torch.full((count,), float(level)))
            else:
                def on_reset(e, level=level):
                    e.backend.set_added_base_mass(ids, torch.full((count,), float(level)))
            roll = rollout_policy(env, policy, commands, cfg.seconds, on_reset=on_reset, pushes=pushes,
                                  push_frame="heading")
            return int(back_in_gait(roll, gait, cfg.judge_window_s, cfg.min_height, cfg.min_gait_similarity).sum())

        search = StatisticsConfig(alpha=stats.alpha, power=stats.power, seed=seed, search=cfg.search,
                                  ladder_levels=cfg.levels(name), bisection_steps=cfg.bisection_steps,
                                  trials_per_level=n, success_target=cfg.success_target)
        try:
            out[name] = find_threshold(trials, search, harder="higher" if higher_is_harder else "lower")
        finally:
            env.close()
    return out


def threshold_value(result: ThresholdResult, cfg: StabilityConfig, name: str) -> float:
    """The threshold as one number per policy: the hardest passing level; censored below (not even the
    easiest level passed), the easy end of the range; censored above, the hard end (the policy is at
    least that good: the range was too small)."""
    if result.level is not None:
        return float(result.level)
    lo, hi = getattr(cfg, f"{name}_range")
    return float(lo if PERTURBATIONS[name][1] else hi)


def threshold_rows(results: dict[str, ThresholdResult], cfg: StabilityConfig, command_vx: float) -> list[dict]:
    """One row per perturbation: the threshold, the level beyond it that failed, the trials and Wilson
    interval at the threshold, what the search could not bound (``censored``) and every tested level."""
    rows = []
    for name, r in results.items():
        at = r.at_level
        rows.append({"perturbation": name, "unit": PERTURBATIONS[name][0], "command_vx": command_vx,
                     "threshold": threshold_value(r, cfg, name), "next_level": r.next_level,
                     "censored": r.censored, "successes": None if at is None else at.successes,
                     "trials": None if at is None else at.trials, "success_lo": None if at is None else at.lo,
                     "success_hi": None if at is None else at.hi, "surely_passed": r.surely_passed,
                     "surely_failed": r.surely_failed, "total_trials": r.total_trials, "method": r.method,
                     "tested": [{"level": t.level, "successes": t.successes, "trials": t.trials,
                                 "lo": t.lo, "hi": t.hi, "passed": t.passed} for t in r.tested]})
    return rows


def evaluate_claims(policy: Policy, gait: str, sim: str, env_cfg, cfg: ClaimsConfig, vx_range: tuple[float, float],
                    reference: GaitPattern | None = None, seed: int = 0, episodes: EpisodeConfig | None = None,
                    stability: StabilityConfig | None = None, statistics: StatisticsConfig | None = None,
                    reference_states=None) -> dict:
    """Both experiments for one policy in one simulator.

    Returns ``{"metrics": flat floats, "tracking": per-command rows, "stability": per-perturbation
    threshold rows, "rollouts": {"tracking": Rollout}, "seconds": {"tracking": s, "stability": s}}``.
    """
    episodes = EpisodeConfig() if episodes is None else episodes
    stability = StabilityConfig() if stability is None else stability
    stats = StatisticsConfig() if statistics is None else statistics
    meta = {"simulator": sim, "gait": gait, "seed": seed, "settle_s": cfg.settle_s}
    k = cfg.episodes
    speeds = tracking_commands(cfg, vx_range)
    cmds = torch.tensor([[v, 0.0, 0.0] for v in speeds for _ in range(k)], dtype=torch.float32)
    started = time.perf_counter()
    env = _env(sim, env_cfg, cmds.shape[0], cfg.seconds, episodes, seed, reference_states)
    try:
        track = rollout_policy(env, policy, cmds, cfg.seconds, meta=meta)
    finally:
        env.close()
    tracking_rows = per_command_tracking(track, cfg.settle_s, stats.alpha)
    base = locomotion_metrics(track, reference, cfg=LocomotionMetricsConfig(settle_s=cfg.settle_s))
    metrics = {"claims_track_rmse_vx": base["track_rmse_vx"], "claims_track_vx_worst_rmse": base["track_vx_worst_rmse"],
               "claims_track_vx_slope": base["track_vx_slope"], "claims_fall_rate": base["fall_rate"]}
    for name in ("footfall_similarity", "raised_foot_contact_fraction"):
        if name in base:
            metrics[f"claims_{name}"] = base[name]
    metrics["claims_track_vx_slope_error"] = abs(1.0 - base["track_vx_slope"])
    seconds = {"tracking": time.perf_counter() - started}

    stability_rows: list[dict] = []
    if stability.enabled:
        started = time.perf_counter()
        middle = speeds[len(speeds) // 2]
        results = stability_thresholds(policy, sim, env_cfg, stability, middle,
                                       own_gait(track, middle, cfg.settle_s), episodes, stats, seed + 1,
                                       reference_states)
        stability_rows = threshold_rows(results, stability, middle)
        for row in stability_rows:
            metrics[f"claims_{row['perturbation']}_threshold"] = row["threshold"]
        seconds["stability"] = time.perf_counter() - started
    metrics = {key: float(v) for key, v in metrics.items() if v is not None and math.isfinite(float(v))}
    return {"metrics": metrics, "tracking": tracking_rows, "stability": stability_rows,
            "rollouts": {"tracking": track}, "seconds": seconds}
