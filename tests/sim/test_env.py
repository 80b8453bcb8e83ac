"""LocomotionEnv against rsl_rl's VecEnv contract, with a real AlienGo reference clip."""

import pytest
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from quadgen.data.formats import read_clip
from quadgen.sim.config import EnvConfig, InitConfig, RandomizationConfig, TerminationConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.state import ReferenceState
from quadgen.utils import rotations as rot

N = 4


class ClipSampler:
    """Reference states at random frames of one clip, velocities by finite differences."""

    def __init__(self, clip):
        self.clip = clip

    def sample_states(self, n, generator=None):
        c = self.clip
        i = torch.randint(0, c.num_frames, (n,), generator=generator)
        quat = c.root_quat[i]
        return ReferenceState(
            base_pos_w=c.root_pos[i].float(), base_quat_w=quat.float(),
            base_lin_vel_w=c.root_lin_vel_world[i].float(),
            base_ang_vel_w=rot.rotate(quat, c.base_ang_vel[i]).float(),
            joint_pos=c.joint_pos[i].float(), joint_vel=c.joint_vel[i].float())


@pytest.fixture(scope="module")
def sampler(mocap_dir):
    return ClipSampler(read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt"))


def _cfg(**kw):
    base = dict(num_envs=N, num_threads=1, randomization=RandomizationConfig(enabled=True, push_interval_s=0.1))
    base.update(kw)
    return EnvConfig(**base)


def test_vecenv_conformance(sampler):
    env = LocomotionEnv(_cfg(), reference=sampler, seed=1)
    assert isinstance(env, VecEnv)
    assert env.num_actions == 12 and env.max_episode_length == 1000
    assert env.style_weight == pytest.approx((1 - 0.3) * 2.0)  # AMP for hardware: lerp 0.3, coefficient 2
    obs = env.get_observations()
    assert isinstance(obs, TensorDict) and obs.batch_size == torch.Size([N])
    assert obs["policy"].shape == (N, 48) and obs["critic"].shape == (N, 51)
    assert obs["policy"].dtype == torch.float32
    assert env.get_amp_observations().shape == (N, 43)
    g = torch.Generator().manual_seed(0)
    for t in range(5):
        obs, rew, dones, extras = env.step(torch.randn(N, 12, generator=g))
        assert rew.shape == (N,) and rew.dtype == torch.float32 and torch.isfinite(rew).all()
        assert dones.shape == (N,) and dones.dtype == torch.bool
        assert extras["time_outs"].shape == (N,) and extras["time_outs"].dtype == torch.bool
        assert extras["amp_obs_next"].shape == (N, 43)
        assert all(not k.startswith("/") for k in extras["log"])
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all()
        assert bool((env.episode_length_buf[~dones] > 0).all()) and bool((env.episode_length_buf[dones] == 0).all())
    # rewards = lerp * (task + regularisation), the style part is the algorithm's
    log = extras["log"]
    assert rew.mean().item() == pytest.approx(0.3 * log["reward/task"].item() + 0.3 * log["reward/regularization"].item(), abs=1e-5)
    assert env.last_joint_targets.shape == (N, 12) and env.last_state.num_envs == N


def test_time_out_resets_and_amp_next_is_pre_reset(sampler):
    never_fail = TerminationConfig(body_contact=False, max_tilt_rad=3.2, min_base_height=-1.0)
    env = LocomotionEnv(_cfg(episode_length_s=0.2, terminations=never_fail), reference=sampler, seed=2)
    assert env.max_episode_length == 10
    env.episode_length_buf[:2] = 5  # envs 0, 1 time out five steps earlier
    zero = torch.zeros(N, 12)
    for t in range(1, 11):
        before = env.episode_length_buf.clone()
        obs, rew, dones, extras = env.step(zero)
        expect_done = (before + 1) >= 10
        assert torch.equal(dones, expect_done) and torch.equal(extras["time_outs"], expect_done), t
        assert torch.equal(env.episode_length_buf, torch.where(expect_done, 0, before + 1))
        amp_now = env.get_amp_observations()
        same = (extras["amp_obs_next"] - amp_now).abs().amax(dim=1) < 1e-6
        assert torch.equal(same, ~expect_done), t  # reset envs: s' is the terminal state, not the new one
        if expect_done.any():
            # the reset envs' observations describe their new state (zero previous action)
            assert torch.equal(obs["policy"][expect_done, 36:], torch.zeros(int(expect_done.sum()), 12))


def test_reference_initialisation_and_fixed_command(sampler):
    env = LocomotionEnv(_cfg(init=InitConfig(reference_fraction=1.0, lift_reference_above_ground=False),
                             randomization=RandomizationConfig(enabled=False)), reference=sampler, seed=3)
    q = env.last_state.joint_pos
    dist = (q[:, None, :] - sampler.clip.joint_pos[None].float()).abs().amax(-1).amin(-1)
    assert dist.max() < 1e-5  # every robot starts in a frame of the clip
    z = env.last_state.base_pos_w[:, 2]
    dz = (z[:, None] - sampler.clip.root_pos[None, :, 2].float()).abs().amin(-1)
    assert dz.max() < 1e-5 and env.last_state.base_pos_w[:, :2].abs().max() == 0.0
    env.set_fixed_command(torch.tensor([1.0, -0.2, 0.5]))
    obs, *_ = env.step(torch.zeros(N, 12))
    cmd = obs["policy"][:, 30:36]
    assert torch.allclose(cmd, torch.tensor([1.0, -0.2, 0.0, 0.0, 0.0, 0.5]).expand(N, 6))
    with pytest.raises(ValueError, match="shape"):
        env.set_fixed_command(torch.zeros(2))


def test_default_backend_matches_config():
    from quadgen.sim.mujoco_backend import MujocoBackend

    with pytest.raises(ValueError, match="num_envs"):
        LocomotionEnv(_cfg(), backend=MujocoBackend("aliengo", N + 1, num_threads=1))


def test_cached_amp_observation_is_that_of_the_current_state(sampler):
    from quadgen.sim.observations import amp_observation

    env = LocomotionEnv(_cfg(episode_length_s=0.1), reference=sampler, seed=2)  # a reset every 5 steps
    g = torch.Generator().manual_seed(1)
    resets = 0
    for _ in range(12):
        _, _, dones, _ = env.step(torch.randn(N, 12, generator=g))
        resets += int(dones.sum())
        torch.testing.assert_close(env.get_amp_observations(), amp_observation(env.last_state))
    env.close()
    assert resets >= N
