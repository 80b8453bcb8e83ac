"""Run a policy with fixed commands in any simulator and record a :class:`Rollout`.

:func:`rollout_policy` drives a :class:`~quadgen.sim.env.LocomotionEnv`
(MuJoCo or PyBullet backend) for a fixed time with one fixed command per
robot. An episode that terminates (body contact, tilt, low trunk) is marked
not alive from that step on and is *not* reset: the robot stays where it
fell, so the recorded arrays stay physical and the metrics ignore it.
Time-outs do not count as falls.

:func:`evaluate_policy` is the cross-simulator evaluation of one gait's
policy: a command sweep (:mod:`quadgen.evaluation.sweep`), K episodes per
command as K parallel robots (MuJoCo: one batched model; PyBullet: one client
per robot), each episode with its own start and world
(:class:`~quadgen.evaluation.config.EpisodeConfig`: random heading, joint
noise, a reference-state start, friction, mass and gains as in training), then
the metrics of :mod:`quadgen.metrics.locomotion`.

A policy is any callable mapping the policy observation (N, 48) to actions
(N, 12) (tensors), e.g. an exported actor or ``lambda obs: torch.zeros(len(obs), 12)``
(hold the default pose).
"""

from __future__ import annotations

import contextlib
import copy
from dataclasses import replace
from typing import Callable, Literal

import numpy as np
import torch
from torch import Tensor

from quadgen.evaluation.config import EpisodeConfig
from quadgen.metrics.rollout import ARRAY_FIELDS, Rollout
from quadgen.evaluation.sweep import CommandRanges, SweepConfig, episode_commands
from quadgen.metrics.locomotion import GaitPattern, LocomotionMetricsConfig, locomotion_metrics
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.registry import make_backend
from quadgen.vocabulary import SIMULATORS

Policy = Callable[[Tensor], Tensor]


@contextlib.contextmanager
def _no_auto_reset(env):
    """Stop ``env.step`` from resetting finished robots for the duration (``env.auto_reset``)."""
    before = env.auto_reset
    env.auto_reset = False
    try:
        yield
    finally:
        env.auto_reset = before


def _np(x: Tensor, dtype=np.float32) -> np.ndarray:
    return x.detach().to("cpu").numpy().astype(dtype, copy=True)


def rollout_policy(env, policy: Policy, commands: Tensor, seconds: float, record: bool = True,
                   meta: dict | None = None, on_reset: Callable[[object], None] | None = None,
                   pushes: dict[int, tuple[Tensor, Tensor]] | None = None,
                   push_frame: Literal["world", "heading"] = "world") -> Rollout | None:
    """Reset ``env``, pin ``commands`` (N, 3) and run ``policy`` for ``seconds``.

    ``on_reset(env)`` runs after the reset (per-robot friction, payload);
    ``pushes[k] = (env_ids, delta_v_w (M, 3))`` adds that velocity to those
    robots' trunks just before step ``k`` (0-based), a scheduled impulse; with
    ``push_frame="heading"`` the change is given in each robot's heading frame
    (x forward, y to its left) and turned into the world frame at that step.
    Returns a :class:`Rollout` of ``round(seconds / env.step_dt)`` policy
    steps (the state reached after each step, ``time`` = seconds since the
    start), or None when ``record`` is False (warm-ups, benchmarks).
    """
    commands = torch.as_tensor(commands, dtype=torch.float32)
    if commands.shape != (env.num_envs, 3):
        raise ValueError(f"rollout_policy: commands must be ({env.num_envs}, 3), got {tuple(commands.shape)}")
    dt = float(env.step_dt)
    steps = max(1, int(round(seconds / dt)))
    names = ("base_pos_w", "base_quat_w", "base_lin_vel_b", "base_ang_vel_b", "joint_pos", "joint_vel",
             "joint_torque")
    rec: dict[str, list[np.ndarray]] = {k: [] for k in names + ("command", "joint_target", "foot_contact", "alive")}
    env.reset()
    if on_reset is not None:
        on_reset(env)
    env.set_fixed_command(commands.to(env.device))
    alive = torch.ones(env.num_envs, dtype=torch.bool)
    pushes = pushes or {}
    with _no_auto_reset(env), torch.no_grad():
        obs = env.get_observations()
        for step in range(steps):
            if step in pushes:
                ids, delta_v = pushes[step]
                if push_frame == "heading":
                    delta_v = _heading_to_world(env.last_state.base_quat_w[ids].to("cpu"), delta_v)
                env.backend.push(ids, delta_v)
            actions = policy(obs["policy"])
            if tuple(actions.shape) != (env.num_envs, 12):
                raise ValueError(f"rollout_policy: the policy returned shape {tuple(actions.shape)}, "
                                 f"expected ({env.num_envs}, 12)")
            obs, _, dones, extras = env.step(actions)
            fell = (dones & ~extras["time_outs"]).to("cpu", torch.bool)
            alive &= ~fell
            if record:
                state = env.last_state
                for k in names:
                    rec[k].append(_np(getattr(state, k)))
                rec["command"].append(_np(env.command))
                rec["joint_target"].append(_np(env.last_joint_targets))
                rec["foot_contact"].append(_np(state.foot_contact, bool))
                rec["alive"].append(alive.numpy().copy())
    if not record:
        return None
    arrays = {k: np.stack(v) for k, v in rec.items()}
    info = {"policy_dt": dt, "robot": env.robot.name, "num_steps": steps,
            "simulator": type(env.backend).__name__, **(meta or {})}
    return Rollout(time=(np.arange(1, steps + 1) * dt).astype(np.float64), meta=info, **arrays)


#: Ground contact of any of these parts is a fall in evaluation, whatever the policy trained with: a
#: robot on its thighs is not walking. (Not the calves: their collision box reaches the toe sphere,
#: see quadgen.sim.config.TerminationConfig.body_contact_parts.)
FALL_PARTS = ("trunk", "hip", "thigh")


def _heading_to_world(quat_w: Tensor, delta_heading: Tensor) -> Tensor:
    """(M, 3) velocity changes from each robot's heading frame (its yaw only) into the world frame."""
    w, x, y, z = quat_w.unbind(-1)
    yaw = torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    c, s = torch.cos(yaw), torch.sin(yaw)
    dx, dy, dz = delta_heading.to(quat_w.dtype).unbind(-1)
    return torch.stack([c * dx - s * dy, s * dx + c * dy, dz], dim=-1)


def evaluation_env_config(env_cfg, num_envs: int, seconds: float, episodes: EpisodeConfig | None = None,
                          fall_parts: tuple[str, ...] = FALL_PARTS):
    """The training env config turned into an evaluation one: ``num_envs``
    robots, each starting and randomised as ``episodes`` says (default
    :class:`EpisodeConfig`: as in training, without its random pushes),
    episodes longer than the run (no time-outs), a fall on any contact of
    ``fall_parts``. A reference-state start needs the env to get a reference
    sampler (``LocomotionEnv(reference=...)``); without one every start is the
    standing pose."""
    episodes = EpisodeConfig() if episodes is None else episodes
    rnd = env_cfg.randomization
    if episodes.randomization == "declared":
        rnd = replace(rnd, friction_range=episodes.friction_range, added_base_mass_range=episodes.added_base_mass_range,
                      kp_scale_range=episodes.kp_scale_range, kd_scale_range=episodes.kd_scale_range)
    rnd = replace(rnd, enabled=episodes.randomization != "off", push_robots=False)
    noise = env_cfg.init.joint_pos_noise if episodes.joint_pos_noise is None else episodes.joint_pos_noise
    return replace(
        copy.deepcopy(env_cfg), num_envs=int(num_envs), episode_length_s=float(seconds) + 1.0, randomization=rnd,
        # the command is pinned after the reset, so a reference start never takes its clip's velocity as command
        init=replace(env_cfg.init, reference_fraction=episodes.reference_fraction, joint_pos_noise=float(noise),
                     random_yaw=episodes.random_yaw, reference_command_fraction=0.0),
        terminations=replace(env_cfg.terminations, body_contact=True, body_contact_parts=tuple(fall_parts)),
    )


def concat_rollouts(parts: list[Rollout]) -> Rollout:
    """Rollouts of the same length side by side (episodes concatenated)."""
    if len(parts) == 1:
        return parts[0]

    arrays = {k: np.concatenate([getattr(p, k) for p in parts], axis=1) for k in ARRAY_FIELDS if k != "time"}
    return Rollout(time=parts[0].time, meta=dict(parts[0].meta), **arrays)


def evaluate_policy(policy: Policy, gait: str, sim: Literal["mujoco", "pybullet"], env_cfg, sweep_cfg: SweepConfig,
                    reference_pattern: GaitPattern | None = None, command_ranges: CommandRanges | None = None,
                    device: str | torch.device = "cpu", episodes: EpisodeConfig | None = None,
                    reference_states=None) -> tuple[dict[str, float], Rollout]:
    """Evaluate ``policy`` (trained for ``gait``) in ``sim`` over the sweep.

    ``command_ranges`` default to the env config's training ranges. Robots are
    simulated ``sweep_cfg.max_envs`` at a time. ``episodes``: how each episode
    starts and is randomised (:func:`evaluation_env_config`); ``reference_states``:
    the reference sampler of its reference-state starts (the gait's test clips,
    :class:`quadgen.rl.motion_library.MotionLibrary`; None: standing starts). Returns the metrics of
    :func:`quadgen.metrics.locomotion.locomotion_metrics` (plus
    ``num_episodes``, ``num_commands``) and the whole :class:`Rollout`.
    """
    if sim not in SIMULATORS:
        raise ValueError(f"evaluate_policy: unknown simulator {sim!r}; choose from {SIMULATORS}")
    ranges = command_ranges or CommandRanges.from_command_config(env_cfg.commands)
    commands = episode_commands(sweep_cfg, ranges)
    parts = []
    for chunk, start in enumerate(range(0, commands.shape[0], sweep_cfg.max_envs)):
        cmds = commands[start:start + sweep_cfg.max_envs]
        cfg = evaluation_env_config(env_cfg, cmds.shape[0], sweep_cfg.seconds, episodes)
        env = LocomotionEnv(cfg, backend=make_backend(sim, cfg), reference=reference_states, device=device,
                            seed=sweep_cfg.seed + chunk)
        try:
            parts.append(rollout_policy(env, policy, cmds, sweep_cfg.seconds,
                                        meta={"simulator": sim, "gait": gait, "seed": sweep_cfg.seed,
                                              "settle_s": sweep_cfg.settle_s}))
        finally:
            env.close()
    rollout = concat_rollouts(parts)
    metrics = locomotion_metrics(rollout, reference_pattern, cfg=LocomotionMetricsConfig(settle_s=sweep_cfg.settle_s))
    metrics["num_episodes"] = float(rollout.num_episodes)
    metrics["num_commands"] = float(commands.shape[0] // sweep_cfg.episodes_per_command)
    return metrics, rollout
