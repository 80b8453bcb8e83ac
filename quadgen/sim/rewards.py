"""Reward terms of the paper (section 1.4 of REFERENCE.md), one small function each.

A term is ``term(env, **params) -> (N,)`` and reads only what the environment
exposes after a step: ``env.last_state`` (:class:`~quadgen.sim.state.RobotState`),
``env.command`` (N, 3: vx, vy, yaw rate), ``env.actions`` /
``env.last_actions`` (N, 12), ``env.joint_acc`` (N, 12), ``env.torque_limit``
(12,), ``env.feet_first_contact`` (N, 4 bool: touchdown this step),
``env.feet_touchdown_air_time`` (N, 4: the air time that ended); its numbers
come as keyword ``params``. Terms are registered by name in
:data:`TASK_TERMS` or :data:`REGULARIZATION_TERMS`. The manager configures
each active term as a :class:`RewardTermCfg` ``(func, weight, params)``, the
shape of mjlab's reward manager (``mjlab.managers.RewardTermCfg``: value =
``func(env, **params) * weight``): the weight is the term's scale in the
config, the params are read from :class:`~quadgen.sim.config.RewardConfig`
through :data:`~quadgen.sim.config.REWARD_TERM_PARAMS`. The style term is the
AMP discriminator's and is added by the learning algorithm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import torch
from torch import Tensor

from quadgen.sim.config import RewardConfig

RewardTerm = Callable[..., Tensor]
TASK_TERMS: dict[str, RewardTerm] = {}
REGULARIZATION_TERMS: dict[str, RewardTerm] = {}


def _register(table: dict[str, RewardTerm]):
    def deco(fn: RewardTerm) -> RewardTerm:
        table[fn.__name__] = fn
        return fn
    return deco


# ------------------------------------------------------------------- task
@_register(TASK_TERMS)
def track_lin_vel_xy_exp(env, sigma: float) -> Tensor:
    """exp(-|v_cmd_xy - v_xy|^2 / sigma), v in the trunk frame."""
    err = (env.command[:, :2] - env.last_state.base_lin_vel_b[:, :2]).square().sum(dim=1)
    return torch.exp(-err / sigma)


@_register(TASK_TERMS)
def track_ang_vel_z_exp(env, sigma: float) -> Tensor:
    """exp(-(w_cmd - w_z)^2 / sigma), yaw rate in the trunk frame."""
    err = (env.command[:, 2] - env.last_state.base_ang_vel_b[:, 2]).square()
    return torch.exp(-err / sigma)


# --------------------------------------------------------- regularisation
@_register(REGULARIZATION_TERMS)
def torques(env) -> Tensor:
    return env.last_state.joint_torque.square().sum(dim=1)


@_register(REGULARIZATION_TERMS)
def action_rate(env) -> Tensor:
    return (env.actions - env.last_actions).square().sum(dim=1)


@_register(REGULARIZATION_TERMS)
def dof_acc(env) -> Tensor:
    return env.joint_acc.square().sum(dim=1)


@_register(REGULARIZATION_TERMS)
def torque_limits(env, soft_limit: float) -> Tensor:
    """sum |max(0, |tau| - soft_limit * tau_lim)|^2."""
    excess = env.last_state.joint_torque.abs() - soft_limit * env.torque_limit
    return excess.clamp(min=0.0).square().sum(dim=1)


@_register(REGULARIZATION_TERMS)
def feet_air_time(env, target_s: float, min_command: float) -> Tensor:
    """sum over feet touching down this step of (t_air - target_s), while the robot is asked to move
    faster than ``min_command`` (Rudin et al. 2022, legged_gym)."""
    air = ((env.feet_touchdown_air_time - target_s) * env.feet_first_contact).sum(dim=1)
    moving = env.command[:, :2].norm(dim=1) > min_command
    return air * moving


# ---------------------------------------------------------------- manager
@dataclass(frozen=True)
class RewardTermCfg:
    """One active term: its value is ``func(env, **params) * weight``.

    ``weight``: the term's scale in the config, already multiplied by the policy step when its group is
    (``RewardConfig.scale_task_by_dt`` / ``scale_regularization_by_dt``, legged_gym's convention).
    """

    name: str
    func: RewardTerm
    weight: float
    params: Mapping[str, float] = field(default_factory=dict)

    def __call__(self, env) -> Tensor:
        return self.func(env, **self.params) * self.weight


class RewardManager:
    """Evaluates the configured terms and their weighted group sum
    (:attr:`RewardConfig.task_coefficient` and :attr:`RewardConfig.regularization_coefficient`)."""

    def __init__(self, cfg: RewardConfig, step_dt: float) -> None:
        self.cfg = cfg
        self.task = term_configs(cfg, cfg.task_terms, TASK_TERMS, "rewards.task_terms",
                                 step_dt if cfg.scale_task_by_dt else 1.0)
        self.regularization = term_configs(cfg, cfg.regularization_terms, REGULARIZATION_TERMS,
                                           "rewards.regularization_terms",
                                           step_dt if cfg.scale_regularization_by_dt else 1.0)

    @property
    def term_names(self) -> list[str]:
        return [t.name for t in self.task] + [t.name for t in self.regularization]

    def compute(self, env) -> tuple[Tensor, dict[str, Tensor]]:
        """(N,) reward and {"reward/<term>": mean scaled term, "reward/task", "reward/regularization"}."""
        log: dict[str, Tensor] = {}
        task = _group(env, self.task, log)
        reg = _group(env, self.regularization, log)
        log["reward/task"] = task.mean()
        log["reward/regularization"] = reg.mean()
        return self.cfg.task_coefficient * task + self.cfg.regularization_coefficient * reg, log


def term_configs(cfg: RewardConfig, scales: Mapping[str, float], table: Mapping[str, RewardTerm], key: str,
                 dt: float) -> list[RewardTermCfg]:
    """The terms of one group with a non-zero scale, weight = scale * ``dt``; an unknown name raises
    ``ValueError`` naming ``key``."""
    unknown = sorted(set(scales) - set(table))
    if unknown:
        raise ValueError(f"{key}: unknown reward terms {unknown}; known: {sorted(table)}")
    return [RewardTermCfg(name, table[name], float(scale) * dt, cfg.term_params(name))
            for name, scale in scales.items() if scale != 0.0]


def _group(env, terms: list[RewardTermCfg], log: dict[str, Tensor]) -> Tensor:
    total = torch.zeros(env.num_envs, device=env.device)
    for term in terms:
        value = term(env)
        log[f"reward/{term.name}"] = value.mean()
        total = total + value
    return total
