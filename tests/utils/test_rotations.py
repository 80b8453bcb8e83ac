import math

import torch

from quadgen.utils import rotations as rot

torch.manual_seed(0)


def _random_quats(n: int) -> torch.Tensor:
    return rot.normalize(torch.randn(n, 4, dtype=torch.float64))


def test_matrix_round_trip_and_against_rotate():
    q = _random_quats(500)
    m = rot.to_matrix(q)
    v = torch.randn(500, 3, dtype=torch.float64)
    assert torch.allclose(m @ v.unsqueeze(-1), rot.rotate(q, v).unsqueeze(-1), atol=1e-12)
    back = rot.from_matrix(m)
    assert torch.allclose(rot.canonical(q), back, atol=1e-10)


def test_multiply_composes_rotations():
    a, b = _random_quats(100), _random_quats(100)
    v = torch.randn(100, 3, dtype=torch.float64)
    assert torch.allclose(rot.rotate(rot.multiply(a, b), v), rot.rotate(a, rot.rotate(b, v)), atol=1e-12)
    assert torch.allclose(rot.rotate_inverse(a, rot.rotate(a, v)), v, atol=1e-12)


def test_order_conversion_is_an_involution():
    q = _random_quats(10)
    assert torch.equal(rot.xyzw_to_wxyz(rot.wxyz_to_xyzw(q)), q)
    assert torch.equal(rot.xyzw_to_wxyz(torch.tensor([1.0, 2.0, 3.0, 4.0])), torch.tensor([4.0, 1.0, 2.0, 3.0]))


def test_rotvec_exp_log():
    r = torch.randn(200, 3, dtype=torch.float64)
    r = r / r.norm(dim=-1, keepdim=True) * torch.rand(200, 1, dtype=torch.float64) * 3.0
    assert torch.allclose(rot.to_rotvec(rot.from_rotvec(r)), r, atol=1e-9)
    tiny = torch.full((1, 3), 1e-9, dtype=torch.float64)
    assert torch.allclose(rot.to_rotvec(rot.from_rotvec(tiny)), tiny, atol=1e-15)


def test_sixd_round_trip():
    q = _random_quats(300)
    assert torch.allclose(rot.sixd_to_quat(rot.quat_to_6d(q)), rot.canonical(q), atol=1e-10)


def test_slerp_constant_rate():
    axis = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    q0 = rot.from_axis_angle(axis, torch.tensor(0.0, dtype=torch.float64))
    q1 = rot.from_axis_angle(axis, torch.tensor(1.2, dtype=torch.float64))
    t = torch.linspace(0, 1, 7, dtype=torch.float64)
    q = rot.slerp(q0.expand(7, 4), q1.expand(7, 4), t)
    assert torch.allclose(rot.yaw_of(q), 1.2 * t, atol=1e-12)


def test_angular_velocity_of_constant_spin():
    dt = 0.01
    rate = torch.tensor([0.3, -0.2, 1.1], dtype=torch.float64)
    t = torch.arange(50, dtype=torch.float64) * dt
    q = rot.from_rotvec(t.unsqueeze(-1) * rate)
    w = rot.angular_velocity(q, dt, frame="world")
    assert torch.allclose(w, rate.expand(50, 3), atol=1e-9)
    wb = rot.angular_velocity(q, dt, frame="body")  # spin about a fixed axis: same in both frames
    assert torch.allclose(wb, rate.expand(50, 3), atol=1e-9)


def test_make_continuous_removes_sign_flips():
    q = _random_quats(1).expand(20, 4).clone()
    q[5:9] *= -1
    out = rot.make_continuous(q)
    assert ((out[1:] * out[:-1]).sum(-1) > 0).all()


def test_euler_matches_urdf_convention():
    # rpy = (0, 0, pi/2): x axis -> y axis
    q = rot.from_euler_xyz(*(torch.tensor(v, dtype=torch.float64) for v in (0.0, 0.0, math.pi / 2)))
    x = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    assert torch.allclose(rot.rotate(q, x), torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64), atol=1e-12)
    # rpy = (pi/2, 0, pi/2): first about x, then about z
    q = rot.from_euler_xyz(*(torch.tensor(v, dtype=torch.float64) for v in (math.pi / 2, 0.0, math.pi / 2)))
    z = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    # z -> (Rx) -> -y -> (Rz) -> +x
    assert torch.allclose(rot.rotate(q, z), torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64), atol=1e-12)
