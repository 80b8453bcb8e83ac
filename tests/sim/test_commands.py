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
