"""The velocity-command sampler and the domain randomiser: ranges, resampling
times, fixed commands, reproducibility by seed; the randomiser on a real MuJoCo
batch (values read back from the model the physics steps)."""

import math

import mujoco
import numpy as np
import pytest
import torch

from quadgen.robots.spec import get_robot
from quadgen.sim.commands import VelocityCommand
from quadgen.sim.config import CommandConfig, RandomizationConfig
from quadgen.sim.mujoco_backend import MujocoBackend
from quadgen.sim.randomization import Randomizer

STEP_DT = 0.02  # policy step of the default env (0.005 s physics x 4)


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


# ----------------------------------------------------------------------------- commands
def test_commands_are_uniform_in_their_ranges_with_small_ones_zeroed():
    cfg = CommandConfig(lin_vel_x=(-1.0, 2.0), lin_vel_y=(-0.3, 0.3), yaw_rate=(-1.5, 1.5), zero_below=0.2)
    n = 20_000
    c = VelocityCommand(cfg, n, STEP_DT, _gen(0))
    c.resample(torch.arange(n))
    cmd = c.command
    assert float(cmd[:, 2].min()) >= -1.5 and float(cmd[:, 2].max()) <= 1.5
    moving = cmd[:, :2].norm(dim=1) > 0
    assert float(cmd[moving, 0].min()) >= -1.0 and float(cmd[moving, 0].max()) <= 2.0
    assert float(cmd[moving, 1].abs().max()) <= 0.3
    # below zero_below the linear command is exactly zero (stand), the yaw rate kept
    assert bool((cmd[moving, :2].norm(dim=1) >= 0.2).all())
    assert bool((cmd[~moving, :2] == 0).all()) and float(cmd[~moving, 2].abs().max()) > 0.5
    # uniform: means at the range centres (zeroing the disc, which is symmetric about
    # vx = 0, leaves the mean of vx unchanged), spreads width / sqrt(12) (the disc
    # changes the vx variance by 0.1 %); 4-sigma bounds for n draws
    for col, (lo, hi) in ((0, (-1.0, 2.0)), (2, (-1.5, 1.5))):
        x = cmd[:, col]
        sd = (hi - lo) / math.sqrt(12)
        assert abs(float(x.mean()) - 0.5 * (lo + hi)) < 4 * sd / math.sqrt(n)
        assert float(x.std()) == pytest.approx(sd, rel=0.03)
    # the share zeroed is the probability that (vx, vy) falls in the 0.2 m/s disc:
    # the disc lies inside the box, so it is pi r^2 / (3 x 0.6)
    p = math.pi * 0.2**2 / (3.0 * 0.6)
    assert float((~moving).double().mean()) == pytest.approx(p, abs=4 * math.sqrt(p * (1 - p) / n))


def test_policy_command_is_the_papers_six_vector():
    c = VelocityCommand(CommandConfig(), 3, STEP_DT, _gen(1))
    c.set_fixed(torch.tensor([[0.5, 0.1, -0.2], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]))
    torch.testing.assert_close(c.policy_command, torch.tensor([[0.5, 0.1, 0, 0, 0, -0.2], [1.0, 0, 0, 0, 0, 0],
                                                               [0.0, 0, 0, 0, 0, 1.0]]))


def test_commands_are_resampled_every_resample_time():
    cfg = CommandConfig(resample_time_s=0.5, zero_below=0.0)
    c = VelocityCommand(cfg, 8, STEP_DT, _gen(2))
    assert c.resample_steps == 25  # 0.5 s / 0.02 s
    c.resample(torch.arange(8))
    first = c.command.clone()
    for _ in range(24):
        c.step()
    torch.testing.assert_close(c.command, first, rtol=0, atol=0)  # held for 24 steps
    # envs 0-3 reset now (a reset resamples): their timer restarts
    c.resample(torch.arange(4))
    early = c.command.clone()
    assert bool((early[:4] != first[:4]).all(dim=1).all()) and torch.equal(early[4:], first[4:])
    c.step()  # step 25 since the start: envs 4-7 draw afresh, 0-3 keep their new command
    assert torch.equal(c.command[:4], early[:4]) and bool((c.command[4:] != first[4:]).all(dim=1).all())
    for _ in range(23):
        c.step()
    assert torch.equal(c.command[:4], early[:4])
    c.step()  # 25 steps after their reset
    assert bool((c.command[:4] != early[:4]).all(dim=1).all())


def test_fixed_command_stops_resampling_until_released():
    c = VelocityCommand(CommandConfig(resample_time_s=0.04), 4, STEP_DT, _gen(3))
    c.set_fixed(torch.tensor([0.8, 0.0, 0.3]))
    for _ in range(10):
        c.step()
    c.resample(torch.arange(4))  # a reset keeps the pinned command too
    torch.testing.assert_close(c.command, torch.tensor([[0.8, 0.0, 0.3]]).expand(4, 3))
    c.release()
    assert not c.fixed and not torch.allclose(c.command, torch.tensor([[0.8, 0.0, 0.3]]).expand(4, 3))
    with pytest.raises(ValueError, match="expected shape"):
        c.set_fixed(torch.zeros(2, 3))


def test_commands_are_reproducible_by_seed():
    def draws(seed):
        c = VelocityCommand(CommandConfig(resample_time_s=0.1), 16, STEP_DT, _gen(seed))
        c.resample(torch.arange(16))
        out = [c.command.clone()]
        for _ in range(20):
            c.step()
            out.append(c.command.clone())
        return torch.stack(out)

    a, b, other = draws(7), draws(7), draws(8)
    assert torch.equal(a, b)
    assert not torch.allclose(a, other)


def test_command_config_ranges_are_validated():
    with pytest.raises(ValueError, match="lin_vel_x"):
        CommandConfig(lin_vel_x=(1.0, -1.0))
    with pytest.raises(ValueError, match="resample_time_s"):
        CommandConfig(resample_time_s=0.0)
    with pytest.raises(ValueError, match="friction_range"):
        RandomizationConfig(friction_range=(2.0, 1.0))
    with pytest.raises(ValueError, match="push_interval_s"):
        RandomizationConfig(push_interval_s=-1.0)


# ----------------------------------------------------------------------------- randomisation
SPEC = get_robot("aliengo")
KP, KD = 40.0, 1.0


def _backend(n):
    return MujocoBackend("aliengo", n, physics_dt=0.005, num_threads=1, randomize_per_env=True)


def _physics(b):
    """(friction of the ground geom, trunk mass, kp (N, 12), kd (N, 12)) per robot, read from the batch."""
    ground = mujoco.mj_name2id(b.model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    trunk = b.joint_map.trunk_body_id
    friction = np.array(b.batch.expand("geom_friction")[:, ground, 0])
    mass = np.array(b.batch.expand("body_mass")[:, trunk])
    kp = np.array(b.batch.expand("actuator_gainprm")[:, :, 0])
    kd = -np.array(b.batch.expand("actuator_biasprm")[:, :, 2])
    return friction, mass, kp, kd


def test_reset_draws_friction_mass_and_gains_in_range_for_those_robots_only():
    cfg = RandomizationConfig(friction_range=(0.3, 1.2), added_base_mass_range=(-1.0, 2.0),
                              kp_scale_range=(0.8, 1.1), kd_scale_range=(0.9, 1.3))
    n = 48
    b = _backend(n)
    f0, m0, kp0, kd0 = _physics(b)
    r = Randomizer(cfg, b, KP, KD, STEP_DT, _gen(0))
    ids = torch.arange(0, n, 2)  # every other robot resets
    r.on_reset(ids)
    f, m, kp, kd = _physics(b)
    odd = np.arange(1, n, 2)
    assert np.array_equal(f[odd], f0[odd]) and np.array_equal(m[odd], m0[odd]) and np.array_equal(kp[odd], kp0[odd])
    e = ids.numpy()
    base = float(b.model.body_mass[b.joint_map.trunk_body_id])
    checks = ((f[e], 0.3, 1.2), (m[e] - base, -1.0, 2.0), (kp[e] / KP, 0.8, 1.1), (kd[e] / KD, 0.9, 1.3))
    for values, lo, hi in checks:
        assert values.min() >= lo - 1e-6 and values.max() <= hi + 1e-6, (lo, hi)
        # spread like a uniform draw (std = width / sqrt(12)), not one value for all
        assert values.std() > 0.6 * (hi - lo) / math.sqrt(12), (lo, hi, values.std())
    # gains differ per joint too (12 draws a robot)
    assert np.unique(kp[e[0]]).size == 12


def test_switches_turn_each_effect_off():
    n = 6
    for flags, changed in ((dict(enabled=False), set()), (dict(randomize_friction=False), {"mass", "kp"}),
                           (dict(randomize_base_mass=False), {"friction", "kp"}),
                           (dict(randomize_gains=False), {"friction", "mass"})):
        b = _backend(n)
        before = dict(zip(("friction", "mass", "kp", "kd"), _physics(b)))
        Randomizer(RandomizationConfig(**flags), b, KP, KD, STEP_DT, _gen(1)).on_reset(torch.arange(n))
        after = dict(zip(("friction", "mass", "kp", "kd"), _physics(b)))
        got = {k for k in ("friction", "mass", "kp") if not np.array_equal(before[k], after[k])}
        assert got == changed, flags


def test_randomisation_is_reproducible_by_seed():
    def draw(seed):
        b = _backend(8)
        Randomizer(RandomizationConfig(), b, KP, KD, STEP_DT, _gen(seed)).on_reset(torch.arange(8))
        return _physics(b)

    a, same, other = draw(5), draw(5), draw(6)
    for x, y, z in zip(a, same, other):
        assert np.array_equal(x, y)
        assert not np.allclose(x, z)


def test_pushes_on_their_timer_within_the_bound():
    cfg = RandomizationConfig(push_interval_s=0.2, push_max_vel_xy=0.7)
    b = _backend(6)
    r = Randomizer(cfg, b, KP, KD, STEP_DT, _gen(2))
    assert r.push_steps == 10  # 0.2 s / 0.02 s
    before = b.state().base_lin_vel_w.clone()
    pushed = r.on_step(torch.tensor([10, 20, 11, 9, 1, 30]))
    assert pushed == 3
    kick = b.state().base_lin_vel_w - before
    assert bool((kick[[2, 3, 4]] == 0).all())
    assert bool((kick[[0, 1, 5], 2].abs() < 1e-6).all())                 # horizontal only
    assert float(kick[[0, 1, 5], :2].abs().max()) <= 0.7 + 1e-6
    assert float(kick[[0, 1, 5], :2].abs().min()) > 0                     # each robot got its own kick
    assert Randomizer(RandomizationConfig(push_robots=False), b, KP, KD, STEP_DT, _gen(2)).on_step(
        torch.tensor([10, 20, 11, 9, 1, 30])) == 0
