"""Every profile trains: one AMP iteration at each profile's network, rollout and buffer sizes
(robots reduced to 8, the update on the CPU), so that no profile can break unseen (issue 13)."""

import dataclasses
import math

import pytest

from quadgen.stages.config import load_config
from quadgen.data.gait import ideal_clip
from quadgen.rl.motion_library import MotionLibrary
from quadgen.stages.policy import env_config, train_config
from quadgen.rl.runner import MemoryLogWriter, make_runner, train
from quadgen.sim.env import LocomotionEnv

ROBOTS = 8


@pytest.mark.parametrize("profile", ["smoke", "cpu", "paper"])
def test_one_iteration_at_the_profiles_sizes(profile, tmp_path):
    cfg = load_config(profile)
    ecfg = dataclasses.replace(env_config(cfg.amp, num_envs=ROBOTS, swing_time_s=0.3, curriculum_start=(0.5, 1.0)),
                               num_threads=1)
    rcfg = dataclasses.replace(train_config(cfg.amp, 0), device="cpu", console="none", max_iterations=1)
    clips = [ideal_clip(ecfg.robot, "trot", 90, speed=v, name=f"trot{i}") for i, v in enumerate((0.5, 1.0))]
    extra = [ideal_clip(ecfg.robot, "trot", 60, speed=1.5, name="generated0")]
    expert = MotionLibrary(clips + extra, ecfg.step_dt)
    env = LocomotionEnv(ecfg, reference=expert, seed=0)
    try:
        writer = MemoryLogWriter()
        runner = make_runner(env, expert, rcfg, tmp_path, writer=writer)
        result = train(runner, 1, init_at_random_ep_len=rcfg.init_at_random_ep_len)
    finally:
        env.close()
    alg = runner.alg
    assert result["iterations_done"] == 1 and result["checkpoint"] is not None
    # the profile's sizes, not defaults: networks, rollout, replay buffer in iterations
    actor_widths = [m.out_features for m in alg.actor.mlp if hasattr(m, "out_features")]
    assert actor_widths[:-1] == list(rcfg.policy.actor_hidden_dims)
    disc_widths = [m.out_features for m in alg.discriminator.trunk if hasattr(m, "out_features")]
    assert disc_widths == list(rcfg.amp.disc_hidden_dims)
    steps = rcfg.ppo.num_steps_per_env
    assert alg.replay_buffer.capacity == rcfg.amp.replay_size(ROBOTS * steps)
    assert len(alg.replay_buffer) == ROBOTS * steps
    for tag in ("Loss/amp_disc", "Loss/amp_style_reward", "Loss/surrogate"):
        value = writer.last(tag)
        assert math.isfinite(value), (tag, value)
    assert writer.last("Loss/amp_style_reward") > 0
