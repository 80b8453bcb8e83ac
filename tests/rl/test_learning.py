"""Learning tests on the real environment (MuJoCo, AlienGo, the arclab walk_turn
expert clip): small, seeded, each well under a minute on one core.

* the AMP discriminator separates expert transitions from random-policy ones;
* a short AMP run (style reward only) makes the policy's transitions look more
  expert-like to its discriminator;
* a short PPO run (task reward only) raises the velocity-tracking reward at a
  fixed command.

Each threshold's reason is written beside it; the measured values are for
these seeds on this code (the runs are deterministic on one thread).
"""

import pytest
import torch

from quadgen.data.formats import read_clip
from quadgen.rl.config import rl_train_config
from quadgen.rl.discriminator import Discriminator
from quadgen.rl.export import deterministic_actions
from quadgen.rl.motion_library import MotionLibrary
from quadgen.rl.runner import MemoryLogWriter, make_runner, train
from quadgen.sim.config import EnvConfig, RandomizationConfig, RewardConfig
from quadgen.sim.env import LocomotionEnv

NUM_ENVS = 64


@pytest.fixture(scope="module")
def expert(mocap_dir):
    return MotionLibrary([read_clip(mocap_dir / "arclab_aliengo" / "walk_turn.txt")], policy_dt=0.02)


def _env(expert, rewards: RewardConfig, command=None, num_envs: int = NUM_ENVS) -> LocomotionEnv:
    # randomisation off: the learning signal, not robustness, is under test
    env = LocomotionEnv(EnvConfig(num_envs=num_envs, num_threads=1, rewards=rewards, episode_length_s=5.0,
                                  randomization=RandomizationConfig(enabled=False)), reference=expert, seed=0)
    if command is not None:
        env.set_fixed_command(torch.tensor(command))
    return env


def _small_rl(iterations: int, disc_hidden=(128, 64)):
    return rl_train_config({
        "policy": {"actor_hidden_dims": [64, 64], "critic_hidden_dims": [64, 64], "init_noise_std": 0.5},
        "ppo": {"num_steps_per_env": 24, "num_learning_epochs": 5, "num_mini_batches": 4},
        "amp": {"disc_hidden_dims": list(disc_hidden), "replay_capacity": 20_000, "batch_size": 256},
        "max_iterations": iterations, "save_interval": 10_000, "console": "none", "seed": 1,
    })


def test_discriminator_separates_expert_from_random_policy_transitions(expert):
    """Random actions (N(0, 1), i.e. 0.25 rad joint-target noise) on the real env
    against expert pairs of the clip, 1280 of each; the discriminator is trained
    with its own loss (LSGAN + gradient penalty) on 75 % and judged on the rest.

    Thresholds: >= 95 % of held-out pairs on the right side of 0 (chance is 50 %,
    measured 100 %), and a style-reward gap of at least half of its 0-1 range
    (the discriminator's reward is the unit one; its coefficient is the reward
    config's; measured gap 0.86)."""
    env = _env(expert, RewardConfig(), num_envs=32)
    g = torch.Generator().manual_seed(0)
    s, s_next = [], []
    for _ in range(40):
        s.append(env.get_amp_observations().clone())
        _, _, _, extras = env.step(torch.randn(32, 12, generator=g))
        s_next.append(extras["amp_obs_next"].clone())  # before any reset: a true transition
    ps, ps_next = torch.cat(s), torch.cat(s_next)
    es, es_next = expert.sample_amp_pairs(ps.shape[0], torch.Generator().manual_seed(1))
    k = int(0.75 * ps.shape[0])
    torch.manual_seed(0)
    disc = Discriminator(hidden=(128, 64))
    disc.update_normalizer(es[:k], es_next[:k], ps[:k], ps_next[:k])
    opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
    gb = torch.Generator().manual_seed(2)
    for _ in range(200):
        i, j = torch.randint(0, k, (256,), generator=gb), torch.randint(0, k, (256,), generator=gb)
        loss = disc.loss(es[i], es_next[i], ps[j], ps_next[j], grad_penalty_weight=10.0)
        opt.zero_grad()
        loss.total.backward()
        opt.step()
    disc.eval()
    with torch.no_grad():
        expert_right = float((disc(es[k:], es_next[k:]) > 0).float().mean())
        policy_right = float((disc(ps[k:], ps_next[k:]) < 0).float().mean())
    assert expert_right >= 0.95 and policy_right >= 0.95, (expert_right, policy_right)
    gap = float(disc.style_reward(es[k:], es_next[k:]).mean() - disc.style_reward(ps[k:], ps_next[k:]).mean())
    assert gap > 0.5, gap


def _mean_style(runner, disc, make_env, steps: int = 100) -> float:
    env = make_env()
    obs = env.get_observations()
    rewards = []
    for _ in range(steps):
        s = env.get_amp_observations().clone()
        obs, _, _, extras = env.step(deterministic_actions(runner, obs["policy"]))
        rewards.append(disc.style_reward(s, extras["amp_obs_next"]).mean())
    return float(torch.stack(rewards).mean())


def test_short_amp_run_raises_its_style_reward(expert, tmp_path):
    """30 AMP iterations with the style reward alone (task and regularisation
    weights 0). The discriminator keeps moving, so the logged style reward first
    falls as it learns; the test therefore scores the initial and the trained
    policy (deterministic actions, 100 steps, 64 robots) with the same, final
    discriminator. Threshold: the trained policy scores at least 1.5x the initial
    one (measured 0.94 vs 0.43, 2.2x); a policy that learnt nothing scores ~1x."""
    rewards = RewardConfig(task_weight=0.0, regularization_weight=0.0, style_weight=1.0)

    def make_env():
        return _env(expert, rewards)

    cfg = _small_rl(30)
    runner = make_runner(make_env(), expert, cfg, log_dir=tmp_path, writer=MemoryLogWriter())
    runner.save(str(tmp_path / "initial.pt"))
    train(runner, iterations=30)
    initial = make_runner(make_env(), expert, cfg, log_dir=None)
    initial.load(str(tmp_path / "initial.pt"))
    disc = runner.alg.discriminator
    disc.eval()
    before, after = _mean_style(initial, disc, make_env), _mean_style(runner, disc, make_env)
    assert after > 1.5 * before, (before, after)


def _tracking(runner, make_env, steps: int = 100) -> tuple[float, float]:
    """(mean linear-velocity tracking term, mean forward speed m/s) of deterministic actions."""
    env = make_env()
    obs = env.get_observations()
    track, speed = [], []
    for _ in range(steps):
        obs, _, _, extras = env.step(deterministic_actions(runner, obs["policy"]))
        track.append(float(extras["log"]["reward/track_lin_vel_xy_exp"]))
        speed.append(float(env.last_state.base_lin_vel_b[:, 0].mean()))
    return sum(track) / steps, sum(speed) / steps


def test_short_ppo_run_raises_tracking_reward_at_a_fixed_command(expert, tmp_path):
    """40 iterations of PPO on the task reward (task weight 1, regularisation 0.5,
    style 0) with the command pinned at 0.5 m/s forward. Scored with deterministic
    actions over 100 steps of 64 robots, initial vs trained policy.

    Thresholds: the tracking term exp(-4 |v_cmd - v|^2) at least 1.5x the initial
    policy's (measured 0.32 -> 0.54, 1.7x) and the mean forward speed up by more
    than 0.1 m/s (measured -0.02 -> +0.13 m/s): the trained robot moves toward
    the command, it does not only stop falling over (standing still would score
    exp(-1) = 0.37 at 0 m/s)."""
    # the paper's weighted sum, with the style term off: a task-only reward
    rewards = RewardConfig(preset="paper", combination="weighted", task_weight=1.0, regularization_weight=0.5,
                           style_weight=0.0)

    def make_env():
        return _env(expert, rewards, command=[0.5, 0.0, 0.0])

    cfg = _small_rl(40, disc_hidden=(32,))  # the discriminator is unused (style weight 0): keep it small
    runner = make_runner(make_env(), expert, cfg, log_dir=tmp_path, writer=MemoryLogWriter())
    runner.save(str(tmp_path / "initial.pt"))
    train(runner, iterations=40)
    initial = make_runner(make_env(), expert, cfg, log_dir=None)
    initial.load(str(tmp_path / "initial.pt"))
    (track0, speed0), (track1, speed1) = _tracking(initial, make_env), _tracking(runner, make_env)
    print(f"tracking {track0:.3f} -> {track1:.3f}, forward speed {speed0:.3f} -> {speed1:.3f} m/s")
    assert track1 > 1.5 * track0, (track0, track1)
    assert speed1 > speed0 + 0.1, (speed0, speed1)
