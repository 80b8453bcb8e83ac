"""PyBullet backend: control law, contacts, frames and the randomisation hooks (real PyBullet)."""

import math

import numpy as np
import pybullet as pb
import pytest
import torch

from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.sim.backend import SimBackend
from quadgen.sim.pybullet_backend import PybulletBackend
from quadgen.sim.state import ReferenceState
from quadgen.utils import rotations as rot

SPEC = get_robot("aliengo")


def ref_state(pos, quat, q, lin=(0, 0, 0), ang=(0, 0, 0), qd=None):
    t = lambda v, n: torch.as_tensor(v, dtype=torch.float32).reshape(1, n)  # noqa: E731
    return ReferenceState(t(pos, 3), t(quat, 4), t(lin, 3), t(ang, 3), t(q, 12), t(np.zeros(12) if qd is None else qd, 12))


@pytest.fixture()
def backend():
    b = PybulletBackend("aliengo", num_envs=2)
    yield b
    b.close()


def test_is_a_sim_backend(backend):
    assert isinstance(backend, SimBackend)


def test_torque_limit_enforced_and_pd_law(backend):
    backend.set_pd_gains(torch.arange(2), torch.tensor([1e4, 40.0]), torch.tensor([0.0, 1.2]))
    far = SPEC.default_joint_pos.float() + torch.tensor([0.5, 1.0, 1.0] * 4)
    lim = SPEC.torque_limit.float()
    s = backend.step(torch.stack([far, far]), 1)
    assert bool((s.joint_torque[0].abs() > lim - 1e-3).all())  # kp 1e4: every joint saturated
    for _ in range(5):  # and never more than the limit, as the (bang-bang) controller chatters
        s = backend.step(torch.stack([far, far]), 4)
        assert bool((s.joint_torque.abs() <= lim + 1e-4).all())
    # first physics step from rest, exact PD at kp 40: tau = clip(40 * error), and it stays below the limit
    backend.reset_to(torch.tensor([1]), ref_state([0, 0, 1.0], [1, 0, 0, 0], SPEC.default_joint_pos))
    target = SPEC.default_joint_pos.float() + 0.3
    s = backend.step(torch.stack([far, target]), 1)
    assert s.joint_torque[1] == pytest.approx(torch.full((12,), 40 * 0.3), abs=1e-4)


def test_standing_pose_stable_and_feet_in_contact(backend):
    targets = SPEC.default_joint_pos.float().expand(2, 12)
    for _ in range(50):  # 1 s at the spec gains
        s = backend.step(targets, 4)
    tilt = torch.acos(-s.projected_gravity[:, 2].clamp(-1, 1))
    print("height", s.base_height.tolist(), "tilt", tilt.tolist())
    assert bool(((s.base_height > 0.27) & (s.base_height < SPEC.ground_standing_height + 0.005)).all())
    assert bool((tilt < 0.2).all())
    assert bool(s.foot_contact.all()) and not bool(s.body_contact.any())
    # stiff gains: the pose is held within a few millimetres of the rigid standing height
    backend.set_pd_gains(torch.arange(2), torch.tensor([200.0, 200.0]), torch.tensor([4.0, 4.0]))
    backend.reset_to(torch.arange(2), ReferenceState(
        torch.tensor([[0, 0, SPEC.ground_standing_height]] * 2), torch.tensor([[1.0, 0, 0, 0]] * 2),
        torch.zeros(2, 3), torch.zeros(2, 3), targets.clone(), torch.zeros(2, 12)))
    for _ in range(50):
        s = backend.step(targets, 4)
    assert s.base_height == pytest.approx(torch.full((2,), SPEC.ground_standing_height), abs=0.015)
    assert s.base_lin_vel_w.norm(dim=1).max() < 0.02


def test_contacts_in_the_air_and_on_the_back(backend):
    backend.reset_to(torch.tensor([0]), ref_state([0, 0, 1.0], [1, 0, 0, 0], SPEC.default_joint_pos))
    upside_down = rot.from_axis_angle(torch.tensor([1.0, 0, 0]), torch.tensor(math.pi))
    backend.reset_to(torch.tensor([1]), ref_state([0, 0, 0.05], upside_down, SPEC.default_joint_pos))
    s = backend.step(SPEC.default_joint_pos.float().expand(2, 12), 2)
    assert not bool(s.foot_contact[0].any()) and not bool(s.body_contact[0])
    assert bool(s.body_contact[1])


def test_frames_and_quaternions_match_torch_fk(backend):
    g = torch.Generator().manual_seed(3)
    quat = rot.normalize(torch.tensor([0.9, 0.2, -0.15, 0.35]))
    q = SPEC.default_joint_pos.float() + 0.3 * (torch.rand(12, generator=g) - 0.5)
    lin, ang = torch.tensor([0.4, -0.2, 0.1]), torch.tensor([0.3, 0.5, -0.7])
    backend.reset_to(torch.tensor([0]), ref_state([0.1, -0.2, 1.0], quat, q, lin, ang))
    s = backend.state()
    assert s.base_quat_w[0] == pytest.approx(quat, abs=1e-6)
    assert s.base_pos_w[0] == pytest.approx(torch.tensor([0.1, -0.2, 1.0]), abs=1e-6)
    # velocities are those of the trunk link origin (not the centre of mass), world frame
    assert s.base_lin_vel_w[0] == pytest.approx(lin, abs=1e-5)
    assert s.base_ang_vel_w[0] == pytest.approx(ang, abs=1e-5)
    kin = get_kinematics("aliengo")
    for _ in range(3):  # also after free flight and ground contact
        fk = kin.forward(s.base_pos_w.double(), s.base_quat_w.double(), s.joint_pos.double()).foot_pos
        err = (fk - s.foot_pos_w.double()).abs().max().item()
        print("toe FK error (m)", err)
        assert err <= 1e-4
        s = backend.step(s.joint_pos + 0.1, 10)


def test_push_mass_and_friction_hooks(backend):
    s0 = backend.state()
    backend.push(torch.tensor([1]), torch.tensor([[0.5, -0.3, 0.0]]))
    s1 = backend.state()
    assert s1.base_lin_vel_w[1] - s0.base_lin_vel_w[1] == pytest.approx(torch.tensor([0.5, -0.3, 0.0]), abs=1e-5)
    assert s1.base_lin_vel_w[0] == pytest.approx(s0.base_lin_vel_w[0], abs=1e-6)
    r = backend._robots[1]
    m0 = pb.getDynamicsInfo(r.body_id, -1, physicsClientId=r.client_id)[0]
    backend.set_added_base_mass(torch.tensor([1]), torch.tensor([1.5]))
    assert pb.getDynamicsInfo(r.body_id, -1, physicsClientId=r.client_id)[0] == pytest.approx(m0 + 1.5)
    backend.set_friction(torch.tensor([1]), torch.tensor([0.3]))
    for link in r.foot_link_indices:
        assert pb.getDynamicsInfo(r.body_id, link, physicsClientId=r.client_id)[1] == pytest.approx(0.3)
    with pytest.raises(ValueError, match="trunk mass"):
        backend.set_added_base_mass(torch.tensor([0]), torch.tensor([-100.0]))
    with pytest.raises(IndexError):
        backend.push(torch.tensor([5]), torch.zeros(1, 3))
