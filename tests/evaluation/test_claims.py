"""The claims evaluation (issues 13 and 22) with a policy that only holds the default pose, in both simulators."""

import math

import numpy as np
import pytest
import torch

from quadgen.evaluation.claims import (
    ClaimsConfig,
    EpisodeConfig,
    StabilityConfig,
    evaluate_claims,
    tracking_commands,
)
from quadgen.evaluation.policy import evaluation_env_config, rollout_policy
from quadgen.sim.config import EnvConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.registry import make_backend
from quadgen.stages.config import build_component


def hold(obs):
    return torch.zeros(obs.shape[0], 12)


def test_commands_and_config_ranges():
    assert tracking_commands(ClaimsConfig(), (0.0, 2.0)) == [0.2, 1.0, 1.8]
    with pytest.raises(ValueError, match="tracking_commands"):
        ClaimsConfig(tracking_commands=2)
    with pytest.raises(ValueError, match="trials_per_level"):
        StabilityConfig(trials_per_level=19)
    with pytest.raises(ValueError, match="friction_range"):
        StabilityConfig(friction_range=(0.0, 1.0))
    with pytest.raises(ValueError, match="push_at_s"):
        StabilityConfig(seconds=2.0, push_at_s=1.5, judge_window_s=1.0)
    with pytest.raises(ValueError, match="reference_fraction"):
        EpisodeConfig(reference_fraction=1.5)
    assert StabilityConfig(search="ladder", ladder_points=3, payload_range=(0.0, 10.0)).levels("payload") == (0, 5, 10)


def test_thigh_contact_is_a_fall_in_evaluation():
    trained = build_component(EnvConfig, {"terminations": {"body_contact_parts": ["trunk"]}}, "env")
    assert set(evaluation_env_config(trained, 2, 5.0).terminations.body_contact_parts) == {"trunk", "hip", "thigh"}


def test_evaluation_episodes_randomise_as_training_without_its_pushes():
    trained = EnvConfig()
    cfg = evaluation_env_config(trained, 4, 5.0)
    assert cfg.randomization.enabled and not cfg.randomization.push_robots
    assert cfg.randomization.friction_range == trained.randomization.friction_range
    assert cfg.init.random_yaw and cfg.init.joint_pos_noise == trained.init.joint_pos_noise
    assert cfg.init.reference_fraction == EpisodeConfig().reference_fraction and cfg.init.reference_command_fraction == 0
    declared = evaluation_env_config(trained, 4, 5.0, EpisodeConfig(randomization="declared", friction_range=(0.6, 0.7)))
    assert declared.randomization.friction_range == (0.6, 0.7)
    fixed = evaluation_env_config(trained, 4, 5.0, EpisodeConfig.fixed())
    assert not fixed.randomization.enabled and not fixed.init.random_yaw and fixed.init.joint_pos_noise == 0.0


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_two_evaluation_episodes_differ_in_start_world_and_motion(sim):
    """Issue 22: the episodes of one command were bit-identical; now each draws its own start and world."""
    env_cfg = evaluation_env_config(EnvConfig(num_threads=1), 2, 1.0)
    env = LocomotionEnv(env_cfg, backend=make_backend(sim, env_cfg), seed=3)
    try:
        roll = rollout_policy(env, hold, torch.zeros(2, 3), 1.0)
    finally:
        env.close()
    q = roll.base_quat_w[0]
    heading = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
    assert abs(heading[0] - heading[1]) > 1e-3
    assert np.abs(roll.joint_pos[0, 0] - roll.joint_pos[0, 1]).max() > 1e-3
    assert np.abs(roll.joint_torque[:, 0] - roll.joint_torque[:, 1]).max() > 1e-2


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_a_heading_frame_push_is_sideways_for_every_robot(sim):
    env_cfg = evaluation_env_config(EnvConfig(num_threads=1), 3, 0.5, EpisodeConfig(randomization="off"))
    env = LocomotionEnv(env_cfg, backend=make_backend(sim, env_cfg), seed=1)
    ids = torch.tensor([0, 1])
    try:
        roll = rollout_policy(env, hold, torch.zeros(3, 3), 0.5, push_frame="heading",
                              pushes={5: (ids, torch.tensor([[0.0, 0.5, 0.0], [0.0, -0.5, 0.0]]))})
    finally:
        env.close()
    vy, vx = roll.base_lin_vel_b[5, :, 1], roll.base_lin_vel_b[5, :, 0]
    assert vy[0] > 0.25 and vy[1] < -0.25 and abs(vy[2]) < 0.05  # the trunk frame: sideways, whatever the heading
    assert np.abs(vx[:2]).max() < 0.15


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_standing_policy_ignores_commands_and_gets_three_thresholds(sim):
    env_cfg = build_component(EnvConfig, {"num_threads": 1}, "env")
    cfg = ClaimsConfig(episodes=2, seconds=1.5, settle_s=0.5)
    stability = StabilityConfig(bisection_steps=1, seconds=1.2, push_at_s=0.4, judge_window_s=0.4)
    out = evaluate_claims(hold, "trotting", sim, env_cfg, cfg, (0.0, 2.0), episodes=EpisodeConfig(reference_fraction=0),
                          stability=stability)
    assert [r["command_vx"] for r in out["tracking"]] == [0.2, 1.0, 1.8]
    m = out["metrics"]
    # a robot that stands ignores its command: slope ~0, its worst RMSE is about the fastest command
    assert abs(m["claims_track_vx_slope"]) < 0.1 and m["claims_track_vx_slope_error"] > 0.9
    assert m["claims_track_vx_worst_rmse"] == pytest.approx(1.8, abs=0.15)
    assert all(r["episodes"] == 2 and 0 <= r["fall_lo"] <= r["fall_rate"] <= r["fall_hi"] <= 1 for r in out["tracking"])
    rows = {r["perturbation"]: r for r in out["stability"]}
    assert set(rows) == {"push", "friction", "payload"}
    for name, row in rows.items():
        assert row["total_trials"] == 20 * len(row["tested"]) and math.isfinite(m[f"claims_{name}_threshold"])
        lo, hi = getattr(stability, f"{name}_range")
        assert lo <= row["threshold"] <= hi
    # standing still is its own gait: no push at all is survived by nearly all of the 20 robots
    easiest = rows["push"]["tested"][0]
    assert easiest["level"] == 0.0 and easiest["successes"] >= 16
