"""MuJoCo backend physics: PD standing, torque limits, frames, resets, randomisation hooks."""

import math

import pytest
import torch

from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.sim.backend import SimBackend
from quadgen.sim.mujoco_backend import MujocoBackend
from quadgen.sim.state import ReferenceState
from quadgen.utils import rotations as rot

ROBOT = get_robot("aliengo")
Q0 = ROBOT.default_joint_pos.float()


def _backend(n):
    return MujocoBackend("aliengo", n, physics_dt=0.005, num_threads=1)


def _hold(b, steps, targets=None):
    targets = Q0.expand(b.num_envs, 12) if targets is None else targets
    for _ in range(steps):
        s = b.step(targets, 4)
    return s


def _state(n, pos, quat=(1.0, 0.0, 0.0, 0.0), lin=(0.0, 0.0, 0.0), ang=(0.0, 0.0, 0.0), q=None, qd=None):
    return ReferenceState(
        base_pos_w=torch.tensor(pos, dtype=torch.float32).expand(n, 3).clone(),
        base_quat_w=torch.tensor(quat, dtype=torch.float32).expand(n, 4).clone(),
        base_lin_vel_w=torch.tensor(lin, dtype=torch.float32).expand(n, 3).clone(),
        base_ang_vel_w=torch.tensor(ang, dtype=torch.float32).expand(n, 3).clone(),
        joint_pos=(Q0 if q is None else q).expand(n, 12).clone(),
        joint_vel=torch.zeros(n, 12) if qd is None else qd,
    )


def test_protocol_and_standing_pd():
    b = _backend(2)
    assert isinstance(b, SimBackend)
    s = _hold(b, 50)  # 1 s at 50 Hz with the default pose as PD targets
    # Upright and standing. With Kp 40 / Kd 1.2 the 20.6 kg AlienGo sags:
    # measured 0.286 m (ground_standing_height 0.392 m), pitched ~13 deg.
    tilt = torch.acos(-s.projected_gravity[:, 2])
    assert bool((tilt < math.radians(25)).all()), tilt
    assert bool((s.base_height > 0.25).all() & (s.base_height < ROBOT.ground_standing_height + 0.01).all()), s.base_height
    assert bool(s.foot_contact.all())
    assert s.base_lin_vel_w.abs().max() < 0.1  # settled


def test_torque_limit_is_enforced():
    b = _backend(2)
    targets = Q0.expand(2, 12).clone()
    # hips driven 4 rad past their +-1.22 rad limits: they rest on the limit
    # with kp * err > 100 N m asked, >> the 44.4 N m limit
    targets[:, 0::3] = torch.tensor([4.0, -4.0, 4.0, -4.0]).repeat(2, 1)
    targets[:, 2::3] -= 1.0
    peak = torch.zeros(12)
    for _ in range(15):
        s = b.step(targets, 4)
        assert bool((s.joint_torque.abs() <= ROBOT.torque_limit.float() + 1e-4).all())
        peak = torch.maximum(peak, s.joint_torque.abs().amax(0))
    assert peak[0::3].min() > 0.999 * 44.4  # the limit is reached, so it is what bounds them


def test_foot_positions_equal_fk_and_reset_is_exact():
    b = _backend(3)
    g = torch.Generator().manual_seed(0)
    q = Q0 + 0.3 * (torch.rand(3, 12, generator=g) - 0.5)
    quat = rot.normalize(torch.tensor([[1.0, 0.1, -0.2, 0.3], [0.9, 0.0, 0.1, -0.4], [1.0, 0.0, 0.0, 0.0]]))
    ref = ReferenceState(
        base_pos_w=torch.tensor([[0.0, 0.0, 0.5], [0.1, -0.2, 0.6], [0.0, 0.0, 0.45]]), base_quat_w=quat,
        base_lin_vel_w=torch.tensor([[0.3, -0.1, 0.0], [1.0, 0.5, 0.2], [0.0, 0.0, 0.0]]),
        base_ang_vel_w=torch.tensor([[0.0, 0.2, 1.0], [0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        joint_pos=q, joint_vel=torch.randn(3, 12, generator=g))
    b.reset_to(torch.arange(3), ref)
    s = b.state()
    for name in ("base_pos_w", "base_quat_w", "base_lin_vel_w", "base_ang_vel_w", "joint_pos", "joint_vel"):
        assert torch.allclose(getattr(s, name), getattr(ref, name), atol=1e-5), name
    fk = get_kinematics("aliengo")
    for _ in range(3):
        s = b.step(q, 4)
        foot = fk.forward(s.base_pos_w.double(), s.base_quat_w.double(), s.joint_pos.double()).foot_pos
        assert (foot - s.foot_pos_w.double()).abs().max() <= 1e-5


def test_angular_velocity_frames():
    """A free-flying trunk pitched 90 deg spinning about world z: MuJoCo keeps the
    body-frame rate; the state must give it in the world frame."""
    b = _backend(1)
    quat = rot.from_euler_xyz(torch.tensor(0.0), torch.tensor(math.pi / 2), torch.tensor(0.0)).float()
    w = torch.tensor([0.0, 0.0, 2.0])
    b.reset_to(torch.arange(1), _state(1, (0.0, 0.0, 5.0), quat.tolist(), ang=w.tolist()))
    q_before = b.state().base_quat_w[0]
    s = b.step(Q0.expand(1, 12), 1)  # one 5 ms physics step
    assert torch.allclose(s.base_ang_vel_w[0], w, atol=0.05), s.base_ang_vel_w
    assert torch.allclose(s.base_ang_vel_b[0], rot.rotate_inverse(quat, w), atol=0.05)
    # the orientation change is a rotation about world z by |w| dt
    delta = rot.to_rotvec(rot.multiply(s.base_quat_w[0], rot.conjugate(q_before)))
    assert torch.allclose(delta, w * 0.005, atol=2e-3), delta


def test_push_friction_mass_and_gain_hooks_change_physics():
    b = _backend(2)
    _hold(b, 10)
    before = b.state().base_lin_vel_w
    b.push(torch.tensor([0]), torch.tensor([[1.0, 0.0, 0.0]]))
    after = b.state().base_lin_vel_w
    assert torch.allclose(after[0] - before[0], torch.tensor([1.0, 0.0, 0.0]), atol=1e-6)
    assert torch.allclose(after[1], before[1])

    # low vs high friction: a 1.5 m/s forward shove slides the slippery robot farther
    b = _backend(2)
    b.set_friction(torch.tensor([0, 1]), torch.tensor([0.05, 1.5]))
    _hold(b, 10)
    x0 = b.state().base_pos_w[:, 0].clone()
    b.push(torch.tensor([0, 1]), torch.tensor([[1.5, 0.0, 0.0], [1.5, 0.0, 0.0]]))
    s = _hold(b, 15)
    slide = s.base_pos_w[:, 0] - x0
    assert slide[0] > slide[1] + 0.05, slide

    # 8 kg on the trunk sags the PD-held robot further
    b = _backend(2)
    b.set_added_base_mass(torch.tensor([1]), torch.tensor([8.0]))
    s = _hold(b, 25)
    assert s.base_height[1] < s.base_height[0] - 0.01, s.base_height

    # stiffer gains sag less
    b = _backend(2)
    b.set_pd_gains(torch.tensor([1]), torch.tensor([120.0]), torch.tensor([2.0]))
    s = _hold(b, 25)
    assert s.base_height[1] > s.base_height[0] + 0.02, s.base_height


def test_rejects_bad_input():
    with pytest.raises(ValueError, match="body_contact_parts"):
        MujocoBackend("aliengo", 1, body_contact_parts=("tail",))
    b = _backend(2)
    with pytest.raises(ValueError, match="joint_targets shape"):
        b.step(torch.zeros(3, 12), 4)
