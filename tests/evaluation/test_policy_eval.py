"""Policy evaluation runner in both simulators (real MuJoCo and PyBullet, short runs)."""

import math

import numpy as np
import pytest
import torch

from quadgen.stages.config import ConfigError, build_component
from quadgen.evaluation.policy import evaluate_policy, evaluation_env_config, make_backend, rollout_policy
from quadgen.metrics.rollout import ARRAY_FIELDS, Rollout
from quadgen.evaluation.sweep import CommandRanges, SweepConfig, episode_commands, sweep_commands
from quadgen.metrics.locomotion import pattern_from_values
from quadgen.sim.config import EnvConfig


def zeros_policy(obs):
    return torch.zeros(obs.shape[0], 12)


def test_sweep_commands_stay_in_range():
    ranges = CommandRanges((0.0, 1.0), (-0.3, 0.3), (-1.0, 1.0))
    cfg = SweepConfig(axes=("vx", "yaw_rate"), vx_points=3, yaw_points=3, episodes_per_command=2)
    cmds = sweep_commands(cfg, ranges)
    # one axis at a time; (0, 0, 0) appears once
    assert cmds.shape == (5, 3)
    assert bool((cmds[:, 1] == 0).all())
    assert bool(((cmds[:, 0] >= 0) & (cmds[:, 0] <= 1) & (cmds[:, 2].abs() <= 1)).all())
    assert episode_commands(cfg, ranges).shape == (10, 3)
    grid = sweep_commands(SweepConfig(axes=("vx", "yaw_rate"), vx_points=3, yaw_points=3, grid=True), ranges)
    assert grid.shape == (9, 3)
    with pytest.raises(ConfigError, match="unknown key"):
        build_component(SweepConfig, {"vx_pts": 3}, "evaluation.sweep")
    with pytest.raises(ValueError, match="axes"):
        SweepConfig(axes=("vz",))


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_evaluate_zero_policy_gives_rollout_and_finite_metrics(sim, tmp_path):
    sweep = SweepConfig(axes=("vx",), vx_points=2, episodes_per_command=2, seconds=1.0, settle_s=0.2, max_envs=3)
    reference = pattern_from_values([0.5] * 4, [0.0, 0.5, 0.5, 0.0])
    metrics, rollout = evaluate_policy(zeros_policy, "trotting", sim, EnvConfig(num_threads=1), sweep, reference)
    assert rollout.num_episodes == 4 and rollout.num_steps == 50  # 2 commands x 2 episodes, in chunks of 3
    assert rollout.meta["simulator"] == sim and rollout.meta["gait"] == "trotting"
    assert np.allclose(rollout.command[0, :, 0], [-1.0, -1.0, 2.0, 2.0])
    for name in ARRAY_FIELDS:
        assert getattr(rollout, name).shape[:1] == (50,), name
    for key in ("track_rmse_vx", "track_rmse_vy", "track_rmse_yaw_rate", "survival_time_s", "fall_rate",
                "gait_duty_FR", "torque_mean_abs", "power_mean_W", "joint_limit_violation_rate",
                "torque_limit_violation_rate", "footfall_similarity"):
        assert math.isfinite(metrics[key]), (key, metrics[key])
    print(sim, {k: round(v, 3) for k, v in metrics.items()})
    # standing still while asked for -1 or 2 m/s: the vx error is about the command's size
    assert 0.8 < metrics["track_rmse_vx"] < 2.0
    assert metrics["gait_duty_FR"] > 0.9  # a held pose keeps its feet down
    path = rollout.save(tmp_path / "r.npz")
    back = Rollout.load(path)
    assert np.array_equal(back.joint_pos, rollout.joint_pos) and back.meta == rollout.meta


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_fallen_episodes_are_not_reset(sim):
    cfg = evaluation_env_config(EnvConfig(num_threads=1), 2, 1.5)
    from quadgen.sim.env import LocomotionEnv

    env = LocomotionEnv(cfg, backend=make_backend(sim, cfg), seed=0)
    # robot 0 holds the pose; robot 1 folds its legs fully and drops onto its belly
    collapse = torch.zeros(2, 12)
    collapse[1] = torch.tensor([0.0, 8.0, -8.0] * 4)
    try:
        rollout = rollout_policy(env, lambda obs: collapse, torch.zeros(2, 3), 1.5)
    finally:
        env.close()
    alive = rollout.alive
    assert alive[:5, 1].all() and not alive[-1, 1]
    first_dead = int(np.argmin(alive[:, 1]))
    assert not alive[first_dead:, 1].any()  # dead stays dead
    # not reset: the fallen trunk stays low instead of jumping back to the standing height
    assert rollout.base_pos_w[first_dead:, 1, 2].max() < 0.3
    assert env.episode_length_buf[1] == rollout.num_steps
