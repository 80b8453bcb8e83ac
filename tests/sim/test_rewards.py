"""Reward and termination terms on hand-made states with hand-computed values."""

import math
from types import SimpleNamespace

import pytest
import torch

from quadgen.sim import rewards as R
from quadgen.sim import terminations as T
from quadgen.sim.config import EnvConfig, RewardConfig, TerminationConfig
from quadgen.sim.env import LocomotionEnv
from quadgen.sim.state import RobotState
from quadgen.utils import rotations as rot

DT = 0.02


def _state(n=2, quat=None, height=0.35, lin_vel_b=None, ang_vel_b=None, torque=None, body_contact=None):
    quat = torch.tensor([[1.0, 0.0, 0.0, 0.0]]).repeat(n, 1) if quat is None else quat
    lin = torch.zeros(n, 3) if lin_vel_b is None else lin_vel_b
    ang = torch.zeros(n, 3) if ang_vel_b is None else ang_vel_b
    pos = torch.zeros(n, 3)
    pos[:, 2] = height
    return RobotState(
        base_pos_w=pos, base_quat_w=quat, base_lin_vel_w=rot.rotate(quat, lin), base_ang_vel_w=rot.rotate(quat, ang),
        joint_pos=torch.zeros(n, 12), joint_vel=torch.zeros(n, 12),
        joint_torque=torch.zeros(n, 12) if torque is None else torque,
        foot_pos_w=torch.zeros(n, 4, 3), foot_contact=torch.ones(n, 4, dtype=torch.bool),
        body_contact=torch.zeros(n, dtype=torch.bool) if body_contact is None else body_contact)


def _env(state, command, **kw):
    n = state.num_envs
    env = SimpleNamespace(
        last_state=state, command=command, num_envs=n, device=torch.device("cpu"),
        cfg=SimpleNamespace(rewards=RewardConfig()), torque_limit=torch.full((12,), 44.4),
        actions=torch.zeros(n, 12), last_actions=torch.zeros(n, 12), joint_acc=torch.zeros(n, 12),
        feet_first_contact=torch.zeros(n, 4, dtype=torch.bool), feet_touchdown_air_time=torch.zeros(n, 4))
    for k, v in kw.items():
        setattr(env, k, v)
    return env


def test_tracking_terms():
    yaw90 = rot.yaw_quaternion(torch.tensor([0.0, math.pi / 2]))
    s = _state(quat=yaw90, lin_vel_b=torch.tensor([[0.5, 0.1, 0.3], [1.0, 0.0, 0.0]]),
               ang_vel_b=torch.tensor([[0.0, 0.0, 0.5], [0.2, 0.0, 1.0]]))
    env = _env(s, torch.tensor([[1.0, 0.0, 1.0], [1.0, 0.0, 1.0]]))
    lin = R.track_lin_vel_xy_exp(env, sigma=0.25)
    ang = R.track_ang_vel_z_exp(env, sigma=0.25)
    # trunk-frame velocities: the second robot faces +y, moves at 1 m/s along its own x
    assert torch.allclose(lin, torch.tensor([math.exp(-4 * (0.25 + 0.01)), 1.0]), atol=1e-6)
    assert torch.allclose(ang, torch.tensor([math.exp(-4 * 0.25), 1.0]), atol=1e-6)


def test_regularization_terms():
    tau = torch.zeros(2, 12)
    tau[0, :3] = torch.tensor([1.0, -2.0, 3.0])
    tau[1, 0], tau[1, 5] = 44.0, -41.0
    a, a_prev = torch.zeros(2, 12), torch.zeros(2, 12)
    a[0, 0], a_prev[0, 0] = 0.5, -0.5
    acc = torch.zeros(2, 12)
    acc[1, 3] = 100.0
    env = _env(_state(torque=tau), torch.zeros(2, 3), actions=a, last_actions=a_prev, joint_acc=acc)
    assert torch.allclose(R.torques(env), torch.tensor([14.0, 44.0**2 + 41.0**2]))
    assert torch.allclose(R.action_rate(env), torch.tensor([1.0, 0.0]))
    assert torch.allclose(R.dof_acc(env), torch.tensor([0.0, 1e4]))
    soft = 0.9 * 44.4  # 39.96
    assert torch.allclose(R.torque_limits(env, soft_limit=0.9), torch.tensor([0.0, (44.0 - soft) ** 2 + (41.0 - soft) ** 2]), atol=1e-4)


def _run_feet(contacts):
    """Drive the environment's air-time bookkeeping with a contact sequence (steps, N, 4)."""
    n = contacts.shape[1]
    fake = SimpleNamespace(step_dt=DT, feet_air_time=torch.zeros(n, 4), _last_contact=torch.zeros(n, 4, dtype=torch.bool))
    for c in contacts:
        LocomotionEnv._update_feet(fake, c)
    return fake


def test_feet_air_time_counts_at_touchdown():
    # foot 0: stance 1 step, swing 10 steps, touchdown; foot 1: swing 30 steps then touchdown
    steps = 32
    c = torch.ones(steps, 1, 4, dtype=torch.bool)
    c[1:11, 0, 0] = False
    c[11:, 0, 0] = True
    c[0:31, 0, 1] = False
    # only the touchdown step of foot 0 (step 11) is rewarded: the contact filter
    # (this or last step) hides the first swing step, so 9 + 1 steps of air = 0.2 s
    fake = _run_feet(c[:12])
    assert fake.feet_first_contact[0].tolist() == [True, False, False, False]
    assert fake.feet_touchdown_air_time[0, 0].item() == pytest.approx(10 * DT)
    env = _env(_state(n=1), torch.tensor([[1.0, 0.0, 0.0]]), feet_first_contact=fake.feet_first_contact,
               feet_touchdown_air_time=fake.feet_touchdown_air_time)
    assert R.feet_air_time(env, target_s=0.5, min_command=0.1).item() == pytest.approx(10 * DT - 0.5)
    env.command = torch.tensor([[0.05, 0.0, 1.0]])  # standing command: no reward
    assert R.feet_air_time(env, target_s=0.5, min_command=0.1).item() == 0.0
    # foot 1 lands at step 31 after 31 steps in the air (never in contact before)
    fake = _run_feet(c)
    assert fake.feet_first_contact[0].tolist() == [False, True, False, False]
    assert fake.feet_touchdown_air_time[0, 1].item() == pytest.approx(32 * DT)
    env = _env(_state(n=1), torch.tensor([[1.0, 0.0, 0.0]]), feet_first_contact=fake.feet_first_contact,
               feet_touchdown_air_time=fake.feet_touchdown_air_time)
    assert R.feet_air_time(env, target_s=0.5, min_command=0.1).item() == pytest.approx(32 * DT - 0.5)


def test_reward_manager_weights_and_logs():
    cfg = RewardConfig(preset="paper")
    tau = torch.zeros(2, 12)
    tau[:, 0] = 10.0
    state = _state(torque=tau, lin_vel_b=torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    env = _env(state, torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    env.cfg.rewards = cfg
    reward, log = R.RewardManager(cfg, DT).compute(env)
    task = torch.tensor([1.0 + 0.5, math.exp(-4.0) + 0.5])
    reg = torch.tensor([-1e-5 * 100.0, -1e-5 * 100.0]) * DT  # legged_gym multiplies regularisation by dt
    assert torch.allclose(reward, 0.2 * task + 0.5 * reg, atol=1e-7)
    assert set(log) >= {"reward/track_lin_vel_xy_exp", "reward/torques", "reward/feet_air_time", "reward/task"}
    assert not any(k.startswith("/") for k in log)
    assert log["reward/torques"].item() == pytest.approx(-1e-3 * DT)
    assert cfg.style_coefficient == pytest.approx(0.8 * 1.0)  # the paper's table: style scale 1
    with pytest.raises(ValueError, match="unknown reward terms"):
        R.RewardManager(RewardConfig(task_terms={"track_speed": 1.0}), DT)


def test_term_parameters_come_from_the_config_keys():
    """Each term's keyword parameters are read from the profile's flat RewardConfig keys, and every
    parameter a term takes is configured (no default hides in a signature)."""
    import inspect

    from quadgen.sim.config import REWARD_TERM_PARAMS

    for name, fn in {**R.TASK_TERMS, **R.REGULARIZATION_TERMS}.items():
        taken = [p for p in inspect.signature(fn).parameters if p != "env"]
        assert sorted(taken) == sorted(REWARD_TERM_PARAMS.get(name, {})), name
    cfg = RewardConfig(tracking_sigma=0.4, soft_torque_limit=0.8, feet_air_time_target=0.25,
                       feet_air_time_min_command=0.3, task_terms={"track_lin_vel_xy_exp": 1.0},
                       regularization_terms={"torque_limits": -1.0, "feet_air_time": 2.0, "torques": 0.0})
    manager = R.RewardManager(cfg, DT)
    terms = {t.name: t for t in manager.task + manager.regularization}
    assert set(terms) == {"track_lin_vel_xy_exp", "torque_limits", "feet_air_time"}  # a zero scale is off
    assert terms["track_lin_vel_xy_exp"].params == {"sigma": 0.4}
    assert terms["torque_limits"].params == {"soft_limit": 0.8} and terms["torque_limits"].weight == -1.0 * DT
    assert terms["feet_air_time"].params == {"target_s": 0.25, "min_command": 0.3}
    tau = torch.zeros(2, 12)
    tau[1, 0] = 44.0
    state = _state(torque=tau, lin_vel_b=torch.tensor([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    env = _env(state, torch.tensor([[1.0, 0.0, 0.0], [0.2, 0.0, 0.0]]),
               feet_first_contact=torch.tensor([[True, False, False, False]] * 2),
               feet_touchdown_air_time=torch.tensor([[0.4, 0.0, 0.0, 0.0]] * 2))
    _, log = manager.compute(env)
    assert log["reward/track_lin_vel_xy_exp"].item() == pytest.approx(
        (math.exp(-0.25 / 0.4) + math.exp(-0.64 / 0.4)) / 2, rel=1e-6)
    assert log["reward/torque_limits"].item() == pytest.approx(-DT * (44.0 - 0.8 * 44.4) ** 2 / 2, rel=1e-5)
    # only the first robot is asked to move faster than 0.3 m/s: (0.4 - 0.25) s of extra air time
    assert log["reward/feet_air_time"].item() == pytest.approx(2.0 * DT * 0.15 / 2, rel=1e-5)


def test_terminations():
    cfg = TerminationConfig(max_tilt_rad=1.0, min_base_height=0.15)
    tilted = rot.from_euler_xyz(torch.tensor(1.2), torch.tensor(0.0), torch.tensor(0.0)).float()
    slight = rot.from_euler_xyz(torch.tensor(0.0), torch.tensor(0.8), torch.tensor(0.0)).float()
    quat = torch.stack([torch.tensor([1.0, 0.0, 0.0, 0.0]), tilted, slight, torch.tensor([1.0, 0.0, 0.0, 0.0])])
    s = _state(n=4, quat=quat, body_contact=torch.tensor([False, False, False, True]))
    s.base_pos_w[2, 2] = 0.1
    assert T.tilt(s, cfg).tolist() == [False, True, False, False]
    assert T.base_height(s, cfg).tolist() == [False, False, True, False]
    assert T.body_contact(s, cfg).tolist() == [False, False, False, True]
    assert T.time_out(torch.tensor([9, 10, 11]), 10).tolist() == [False, True, True]
    assert set(T.active_terms(TerminationConfig(body_contact=False))) == {"tilt", "base_height"}


def test_config_builds_from_mapping():
    from quadgen.stages.config import ConfigError, build_component

    cfg = build_component(EnvConfig, {"num_envs": 8, "commands": {"lin_vel_x": [0.5, 1.5]},
                                      "rewards": {"task_weight": 0.3}}, "rl.env")
    assert cfg.commands.lin_vel_x == (0.5, 1.5) and cfg.rewards.task_weight == 0.3
    assert cfg.step_dt == pytest.approx(0.02)
    with pytest.raises(ConfigError, match="rl.env.commands.speed"):
        build_component(EnvConfig, {"commands": {"speed": 1}}, "rl.env")
    with pytest.raises(ConfigError, match="low <= high"):
        build_component(EnvConfig, {"commands": {"lin_vel_x": [2.0, 1.0]}}, "rl.env")


def test_default_lerp_gives_the_task_its_configured_share_of_the_step_reward():
    """AMP for hardware: r = 0.7 * 2 * r_style + 0.3 * r_task with per-step tracking scales 1.5 + 0.5.
    A robot tracking perfectly (task terms 1, no regularisation) that looks expert (r_style = 1)
    gets 0.3 * 2 from the task and 0.7 * 2 from the style: the task's share is the lerp."""
    for lerp in (0.3, 0.45):
        cfg = RewardConfig(task_lerp=lerp)
        state = _state(lin_vel_b=torch.tensor([[1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]))
        env = _env(state, torch.tensor([[1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]))
        env.cfg.rewards = cfg
        task_part, _ = R.RewardManager(cfg, DT).compute(env)
        style_part = cfg.style_coefficient * torch.ones(2)
        share = task_part / (task_part + style_part)
        assert torch.allclose(share, torch.full((2,), lerp), atol=1e-6)
    assert RewardConfig().style_coefficient == pytest.approx(0.7 * 2.0)
    # the paper's balance is the named alternative; an explicit field overrides its preset
    paper = RewardConfig(preset="paper", style_reward_scale=2.0)
    assert (paper.task_coefficient, paper.regularization_coefficient, paper.style_coefficient) == (0.2, 0.5, 1.6)
    with pytest.raises(ValueError, match="task_lerp"):
        RewardConfig(task_lerp=1.5)
