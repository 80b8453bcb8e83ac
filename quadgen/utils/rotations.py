"""Batched rotation maths in torch.

Convention used everywhere in quadgen: quaternions are **(w, x, y, z)**, unit
norm, Hamilton product, active rotation (``rotate(q, v) = q v q*``). That is
MuJoCo's order; PyBullet and the AMP JSON files use (x, y, z, w) and are
converted at the file/simulator boundary with :func:`xyzw_to_wxyz` and
:func:`wxyz_to_xyzw`, nowhere else.

The 6D rotation representation is the first two *columns* of the rotation
matrix (Zhou et al. 2019, "On the Continuity of Rotation Representations in
Neural Networks"), flattened as (c0x, c0y, c0z, c1x, c1y, c1z).

Every function accepts arbitrary leading batch dimensions.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor


def xyzw_to_wxyz(q: Tensor) -> Tensor:
    return torch.cat([q[..., 3:4], q[..., :3]], dim=-1)


def wxyz_to_xyzw(q: Tensor) -> Tensor:
    return torch.cat([q[..., 1:4], q[..., 0:1]], dim=-1)


def normalize(q: Tensor, eps: float = 1e-12) -> Tensor:
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def conjugate(q: Tensor) -> Tensor:
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def multiply(a: Tensor, b: Tensor) -> Tensor:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        dim=-1,
    )


def rotate(q: Tensor, v: Tensor) -> Tensor:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def rotate_inverse(q: Tensor, v: Tensor) -> Tensor:
    return rotate(conjugate(q), v)


def to_matrix(q: Tensor) -> Tensor:
    w, x, y, z = q.unbind(-1)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rows = [
        1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
        2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
        2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
    ]
    return torch.stack(rows, dim=-1).reshape(q.shape[:-1] + (3, 3))


def from_matrix(m: Tensor) -> Tensor:
    """Rotation matrix (..., 3, 3) -> unit quaternion with w >= 0.

    Uses the numerically stable branch selection of Shepperd's method, done
    branch-free over the batch by picking the largest of the four candidates.
    """
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    candidates = torch.stack(
        [
            1 + m00 + m11 + m22,
            1 + m00 - m11 - m22,
            1 - m00 + m11 - m22,
            1 - m00 - m11 + m22,
        ],
        dim=-1,
    )
    best = candidates.argmax(dim=-1, keepdim=True)
    s = torch.sqrt(candidates.gather(-1, best).clamp_min(1e-12)).squeeze(-1) * 2.0
    d21 = m[..., 2, 1] - m[..., 1, 2]
    d02 = m[..., 0, 2] - m[..., 2, 0]
    d10 = m[..., 1, 0] - m[..., 0, 1]
    s01 = m[..., 0, 1] + m[..., 1, 0]
    s02 = m[..., 0, 2] + m[..., 2, 0]
    s12 = m[..., 1, 2] + m[..., 2, 1]
    q_w = torch.stack([s / 4, d21 / s, d02 / s, d10 / s], -1)
    q_x = torch.stack([d21 / s, s / 4, s01 / s, s02 / s], -1)
    q_y = torch.stack([d02 / s, s01 / s, s / 4, s12 / s], -1)
    q_z = torch.stack([d10 / s, s02 / s, s12 / s, s / 4], -1)
    all_q = torch.stack([q_w, q_x, q_y, q_z], dim=-2)
    q = all_q.gather(-2, best.unsqueeze(-1).expand(best.shape[:-1] + (1, 4))).squeeze(-2)
    return canonical(normalize(q))


def canonical(q: Tensor) -> Tensor:
    """Pick the hemisphere with w >= 0 (q and -q are the same rotation)."""
    return torch.where(q[..., :1] < 0, -q, q)


def make_continuous(q: Tensor, dim: int = 0) -> Tensor:
    """Flip signs along time so consecutive quaternions lie in one hemisphere.

    Needed before any interpolation or finite difference of a quaternion track.
    """
    if q.shape[dim] < 2:
        return q
    qt = q.movedim(dim, 0)
    dots = (qt[1:] * qt[:-1]).sum(-1)
    flips = torch.cumprod(torch.where(dots < 0, -1.0, 1.0).to(q.dtype), dim=0)
    signs = torch.cat([torch.ones_like(flips[:1]), flips], dim=0).unsqueeze(-1)
    return (qt * signs).movedim(0, dim)


def from_axis_angle(axis: Tensor, angle: Tensor) -> Tensor:
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    half = 0.5 * angle.unsqueeze(-1)
    return torch.cat([torch.cos(half), torch.sin(half) * axis], dim=-1)


def from_rotvec(rotvec: Tensor) -> Tensor:
    """Exponential map: rotation vector (..., 3) -> quaternion."""
    angle = rotvec.norm(dim=-1, keepdim=True)
    half = 0.5 * angle
    # sin(x/2)/x -> 1/2 as x -> 0; the Taylor branch keeps gradients finite.
    small = angle < 1e-6
    k = torch.where(small, 0.5 - angle**2 / 48.0, torch.sin(half) / angle.clamp_min(1e-12))
    return torch.cat([torch.cos(half), k * rotvec], dim=-1)


def to_rotvec(q: Tensor) -> Tensor:
    """Logarithm map: quaternion -> rotation vector with angle in [0, pi]."""
    q = canonical(q)
    v = q[..., 1:]
    s = v.norm(dim=-1, keepdim=True)
    angle = 2.0 * torch.atan2(s, q[..., :1])
    k = torch.where(s < 1e-6, 2.0 / q[..., :1].clamp_min(1e-12), angle / s.clamp_min(1e-12))
    return k * v


def from_euler_xyz(roll: Tensor, pitch: Tensor, yaw: Tensor) -> Tensor:
    """Extrinsic X then Y then Z (R = Rz Ry Rx), as URDF ``rpy``."""
    ones = torch.ones_like(roll)
    zeros = torch.zeros_like(roll)
    qx = from_axis_angle(torch.stack([ones, zeros, zeros], -1), roll)
    qy = from_axis_angle(torch.stack([zeros, ones, zeros], -1), pitch)
    qz = from_axis_angle(torch.stack([zeros, zeros, ones], -1), yaw)
    return multiply(qz, multiply(qy, qx))


def yaw_of(q: Tensor) -> Tensor:
    """Heading angle about world z of the body x axis."""
    fwd = rotate(q, torch.tensor([1.0, 0.0, 0.0], dtype=q.dtype, device=q.device).expand(q.shape[:-1] + (3,)))
    return torch.atan2(fwd[..., 1], fwd[..., 0])


def yaw_quaternion(yaw: Tensor) -> Tensor:
    half = 0.5 * yaw
    zeros = torch.zeros_like(yaw)
    return torch.stack([torch.cos(half), zeros, zeros, torch.sin(half)], dim=-1)


def slerp(q0: Tensor, q1: Tensor, t: Tensor) -> Tensor:
    """Shortest-path spherical interpolation; ``t`` broadcasts as (..., 1) or (...)."""
    if t.dim() == q0.dim() - 1:
        t = t.unsqueeze(-1)
    dot = (q0 * q1).sum(-1, keepdim=True)
    q1 = torch.where(dot < 0, -q1, q1)
    dot = dot.abs().clamp(max=1.0)
    theta = torch.acos(dot)
    sin_theta = torch.sin(theta)
    near = sin_theta < 1e-6
    w0 = torch.where(near, 1.0 - t, torch.sin((1.0 - t) * theta) / sin_theta.clamp_min(1e-12))
    w1 = torch.where(near, t, torch.sin(t * theta) / sin_theta.clamp_min(1e-12))
    return normalize(w0 * q0 + w1 * q1)


def angular_velocity(q: Tensor, dt: float, frame: str = "world") -> Tensor:
    """Angular velocity from a quaternion track (T, ..., 4) by central differences.

    ``frame='world'`` gives omega in the world frame, ``'body'`` in the rotating
    body frame. End frames use one-sided differences; output has T rows.
    """
    q = make_continuous(q, dim=0)
    T = q.shape[0]
    if T < 2:
        return torch.zeros(q.shape[:-1] + (3,), dtype=q.dtype, device=q.device)
    nxt = torch.cat([q[1:], q[-1:]], dim=0)
    prv = torch.cat([q[:1], q[:-1]], dim=0)
    span = torch.full((T,), 2.0, dtype=q.dtype, device=q.device)
    span[0] = 1.0
    span[-1] = 1.0
    span = span.reshape((T,) + (1,) * (q.dim() - 1))
    if frame == "world":
        delta = multiply(nxt, conjugate(prv))
    elif frame == "body":
        delta = multiply(conjugate(prv), nxt)
    else:
        raise ValueError(f"frame must be 'world' or 'body', got {frame!r}")
    return to_rotvec(delta) / (span * dt)


def matrix_to_6d(m: Tensor) -> Tensor:
    return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)


def sixd_to_matrix(d6: Tensor) -> Tensor:
    """Gram-Schmidt of the two predicted columns (Zhou et al. 2019)."""
    a1, a2 = d6[..., :3], d6[..., 3:6]
    b1 = a1 / a1.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    a2p = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = a2p / a2p.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack([b1, b2, b3], dim=-1)


def quat_to_6d(q: Tensor) -> Tensor:
    return matrix_to_6d(to_matrix(q))


def sixd_to_quat(d6: Tensor) -> Tensor:
    return from_matrix(sixd_to_matrix(d6))


def wrap_angle(a: Tensor) -> Tensor:
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi
