"""Command curriculum, reference-velocity first commands and random initial episode lengths (issue 13.3)."""

import math

import pytest
import torch

from quadgen.stages.config import build_component
from quadgen.sim.commands import VelocityCommand
from quadgen.sim.config import CommandConfig, EnvConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.state import ReferenceState
from quadgen.utils import rotations as rot


def _commands(**kw):
    cfg = CommandConfig(lin_vel_x=(-1.0, 2.0), **kw)
    return VelocityCommand(cfg, 2000, 0.02, torch.Generator().manual_seed(0))


def test_curriculum_starts_in_its_range_and_widens_only_on_good_tracking():
    cmd = _commands(curriculum_start=(0.5, 1.0), curriculum_threshold=0.7, curriculum_step=0.1)
    cmd.resample(torch.arange(2000))
    vx = cmd.command[:, 0]
    assert vx.min() >= 0.5 and vx.max() <= 1.0 and vx.max() - vx.min() > 0.45
    assert not cmd.update_curriculum(0.69) and cmd.vx_range == (0.5, 1.0)
    assert cmd.update_curriculum(0.71)
    assert cmd.vx_range == pytest.approx((0.4, 1.1))
    for _ in range(40):
        cmd.update_curriculum(0.9)
    assert cmd.vx_range == pytest.approx((-1.0, 2.0))  # never beyond lin_vel_x
    cmd.resample(torch.arange(2000))
    assert cmd.command[:, 0].min() < -0.9 and cmd.command[:, 0].max() > 1.9
    # off: the whole range from the start; without a start range likewise
    for off in (_commands(curriculum=False, curriculum_start=(0.5, 1.0)), _commands()):
        assert off.vx_range == (-1.0, 2.0)
        assert not off.update_curriculum(0.99)
    # a start range outside lin_vel_x is clipped into it
    assert CommandConfig(lin_vel_x=(0.0, 1.0), curriculum_start=(-0.5, 0.4)).curriculum_start == (0.0, 0.4)


def test_assign_clips_into_the_ranges_and_zeroes_slow_commands():
    cmd = _commands()
    cmd.assign(torch.tensor([0, 1, 2]), torch.tensor([[3.0, 0.5, 2.0], [0.1, 0.05, 0.3], [1.2, -0.1, -0.4]]))
    assert torch.allclose(cmd.command[:3], torch.tensor([[2.0, 0.3, 1.57], [0.0, 0.0, 0.3], [1.2, -0.1, -0.4]]))


class MovingSampler:
    """Reference states at the standing pose facing +y (yaw 90 deg), moving 1.3 m/s along the trunk's x,
    0.1 m/s to its left and turning at 0.4 rad/s."""

    def sample_states(self, n, generator=None):
        from quadgen.robots.spec import get_robot

        spec = get_robot("aliengo")
        quat = rot.yaw_quaternion(torch.full((n,), math.pi / 2))
        pos = torch.zeros(n, 3)
        pos[:, 2] = spec.ground_standing_height
        return ReferenceState(base_pos_w=pos, base_quat_w=quat,
                              base_lin_vel_w=rot.rotate(quat, torch.tensor([[1.3, 0.1, 0.0]]).expand(n, 3)),
                              base_ang_vel_w=torch.tensor([[0.0, 0.0, 0.4]]).expand(n, 3).clone(),
                              joint_pos=spec.default_joint_pos.float().expand(n, 12).clone(),
                              joint_vel=torch.zeros(n, 12))


def test_half_of_the_reference_resets_take_the_frames_own_velocity_as_command():
    n = 64
    cfg = build_component(EnvConfig, {"num_envs": n, "num_threads": 1, "randomization": {"enabled": False},
                                      "commands": {"lin_vel_x": [-1.0, 2.0]},
                                      "init": {"reference_fraction": 1.0, "reference_command_fraction": 0.5}}, "env")
    env = LocomotionEnv(cfg, reference=MovingSampler(), seed=3)
    try:
        own = (env.command - torch.tensor([1.3, 0.1, 0.4])).abs().amax(dim=1) < 1e-5
        # Binomial(64, 0.5): 32 +- 4; +-12 is three standard deviations
        assert 20 <= int(own.sum()) <= 44
        others = env.command[~own]
        assert (others - torch.tensor([1.3, 0.1, 0.4])).abs().amax(dim=1).min() > 1e-3  # drawn, not copied
    finally:
        env.close()


def test_training_starts_at_random_episode_lengths():
    from quadgen.rl.config import RLTrainConfig, rl_train_config
    from quadgen.rl.motion_library import MotionLibrary
    from quadgen.rl.runner import make_runner, train
    from quadgen.data.gait import ideal_clip

    assert RLTrainConfig().init_at_random_ep_len
    cfg = build_component(EnvConfig, {"num_envs": 16, "num_threads": 1, "randomization": {"enabled": False}}, "env")
    clip = ideal_clip("aliengo", "trot", 60)
    expert = MotionLibrary([clip], cfg.step_dt)
    env = LocomotionEnv(cfg, reference=expert, seed=0)
    try:
        rcfg = rl_train_config({"ppo": {"num_steps_per_env": 4, "num_mini_batches": 1, "num_learning_epochs": 1},
                                "policy": {"actor_hidden_dims": [16], "critic_hidden_dims": [16]},
                                "amp": {"disc_hidden_dims": [16], "num_updates": 1}, "console": "none"})
        runner = make_runner(env, expert, rcfg, log_dir=None)
        train(runner, 1, init_at_random_ep_len=rcfg.init_at_random_ep_len)
        lengths = env.episode_length_buf
        # from 0 every episode would be 4 steps old; random starts spread over the 1000-step episode
        assert int(lengths.max() - lengths.min()) > 100
    finally:
        env.close()


def test_env_widens_the_curriculum_only_after_episodes_that_tracked_for_their_whole_length():
    def run(episode_length_s, min_base_height):
        values = {"num_envs": 8, "num_threads": 1, "episode_length_s": episode_length_s,
                  "randomization": {"enabled": False}, "init": {"joint_pos_noise": 0.0},
                  "commands": {"lin_vel_x": [-1.0, 1.0], "curriculum_start": [0.0, 0.0], "zero_below": 0.2},
                  "terminations": {"min_base_height": min_base_height}}
        env = LocomotionEnv(build_component(EnvConfig, values, "env"), seed=0)
        try:
            for _ in range(12):  # standing robots asked to stand: vx tracking ~1 every step
                env.step(torch.zeros(8, 12))
            return env.commands.vx_range
        finally:
            env.close()

    # 10-step episodes that time out having tracked throughout: the range widens by one step
    assert run(0.2, 0.15) == pytest.approx((-0.1, 0.1))
    # the same robots "fall" at once (the height limit is above them): 1-step episodes never widen it
    assert run(0.2, 0.5) == (0.0, 0.0)


def test_curriculum_decides_at_most_once_per_episode_length_when_resets_are_spread():
    """Issue 21: episodes end at every step once their lengths are spread (training starts at random
    episode lengths); the range may still change only once per episode length (legged_gym), judged on
    every episode that ended since the last decision, not widen at every reset."""
    n, episode_steps, steps = 16, 10, 60
    values = {"num_envs": n, "num_threads": 1, "episode_length_s": 0.2,
              "randomization": {"enabled": False}, "init": {"joint_pos_noise": 0.0},
              "commands": {"lin_vel_x": [-2.0, 2.0], "curriculum_start": [0.0, 0.0], "zero_below": 0.2,
                           "curriculum_threshold": 0.3}}
    env = LocomotionEnv(build_component(EnvConfig, values, "env"), seed=0)
    try:
        assert env.max_episode_length == episode_steps
        env.episode_length_buf[:] = torch.arange(n) % episode_steps  # a reset at every step
        changed_at, resets = [], 0
        for step in range(1, steps + 1):
            _, _, dones, extras = env.step(torch.zeros(n, 12))
            resets += int(dones.sum())
            if extras["log"]["curriculum/changed"]:
                changed_at.append(step)
        assert resets >= steps  # at least one reset a step: the old rule would have widened each time
        # standing robots asked to stand track well: it widens, once per episode length
        assert len(changed_at) == steps // episode_steps, changed_at
        assert all(b - a >= episode_steps for a, b in zip(changed_at, changed_at[1:])), changed_at
        assert env.commands.vx_range == pytest.approx((-0.1 * len(changed_at), 0.1 * len(changed_at)))
    finally:
        env.close()


def test_no_forward_command_under_the_floor_but_a_share_of_stand_commands():
    """Issue 21: with a floor, draws skip (-floor, floor) uniformly and a set share is zero (stand) on
    purpose; legged_gym's zero_below 0.2 on tripod's interquartile speeds zeroed 96 % instead."""
    n = 20000
    old = VelocityCommand(CommandConfig(lin_vel_x=(-0.12, 0.21), lin_vel_y=(0.0, 0.0), zero_below=0.2), n, 0.02,
                          torch.Generator().manual_seed(0))
    old.resample(torch.arange(n))
    assert float((old.command[:, 0] == 0).float().mean()) > 0.9  # the measurement the issue quotes
    cfg = CommandConfig(lin_vel_x=(-1.0, 2.0), lin_vel_y=(0.0, 0.0), zero_below=0.0, min_forward_speed=0.35,
                        stand_share=0.1)
    cmd = VelocityCommand(cfg, n, 0.02, torch.Generator().manual_seed(1))
    cmd.resample(torch.arange(n))
    vx = cmd.command[:, 0]
    stand = vx == 0
    # Binomial(20000, 0.1): 2000 +- 42; +-200 is far outside chance
    assert 1800 < int(stand.sum()) < 2200
    walking = vx[~stand]
    assert float(walking.abs().min()) >= 0.35 and float(walking.min()) >= -1.0 and float(walking.max()) <= 2.0
    # uniform over [-1, -0.35] u [0.35, 2]: 0.65 / 2.3 of the walking draws go backward
    assert abs(float((walking < 0).float().mean()) - 0.65 / 2.3) < 0.02
    assert float(walking[walking > 0].min()) < 0.37 and float(walking[walking < 0].max()) > -0.37  # up to the edge
    assert bool((cmd.command[stand, 2] != 0).all())  # standing keeps its yaw-rate command


def test_floor_on_ranges_inside_it_and_on_assigned_commands():
    from quadgen.sim.commands import draw_outside_floor, push_outside_floor

    u = torch.rand(1000, generator=torch.Generator().manual_seed(2))
    assert bool((draw_outside_floor(u, -0.1, 0.2, 0.35) == 0.35).all())  # wholly inside: the nearer edge
    assert bool((draw_outside_floor(u, -0.3, 0.1, 0.35) == -0.35).all())
    one_sided = draw_outside_floor(u, 0.2, 0.6, 0.35)
    assert float(one_sided.min()) >= 0.35 and float(one_sided.max()) <= 0.6
    vx = torch.tensor([0.1, -0.1, 0.0, 0.5, -0.5])
    assert push_outside_floor(vx, -1.0, 2.0, 0.35).tolist() == pytest.approx([0.35, -0.35, 0.35, 0.5, -0.5])
    assert push_outside_floor(vx, 0.35, 2.0, 0.35).tolist() == pytest.approx([0.35, 0.35, 0.35, 0.5, -0.5])
    # assign clips into the range first, then out of the gap: a slow reference frame is asked to walk
    cmd = VelocityCommand(CommandConfig(lin_vel_x=(0.35, 0.5), zero_below=0.0, min_forward_speed=0.35), 3, 0.02,
                          torch.Generator().manual_seed(0))
    cmd.assign(torch.arange(3), torch.tensor([[0.05, 0.0, 0.1], [-0.2, 0.0, 0.0], [0.45, 0.0, 0.0]]))
    assert cmd.command[:, 0].tolist() == pytest.approx([0.35, 0.35, 0.45])
