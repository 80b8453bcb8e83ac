"""Frame state representation shared by the motion generator.

Paper (In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion, Sec. "Data Formatting"): the state of one frame is

    s = {p_root (world, 3), R_root (world orientation), q (joint angles)}

We store it as one flat tensor ``(..., 9 + J)`` with J = 12 by default:

    s[..., 0:3]   root position, world frame, metres
    s[..., 3:9]   root orientation, 6D (first two columns of the rotation
                  matrix, Zhou et al. 2019), world frame
    s[..., 9:]    joint angles in the canonical order (FR, FL, RR, RL) x
                  (hip, thigh, calf), radians

Heading frame (our choice, the paper is silent). Networks never see the
world x/y position or the world yaw: they would have to learn translation
and heading invariance from data. Instead every state is expressed in the
*heading frame* of the current frame ``s^t``: origin at the ground
projection (x, y, 0) of the current root, x axis along the current heading
(yaw of the body x axis), z up. In that frame the current state itself
becomes ``[0, 0, h, tilt 6D, q]`` (:func:`relative_state` of ``s^t`` to
itself), and a change of state is

    delta = relative_state(s^{t+1}, s^t) - relative_state(s^t, s^t)

which is what the CMoE decoder predicts; :func:`apply_delta` turns it back
into a world state (the paper's ``s^{t+1} = s^t + delta s^{t+1}``, taken in
the heading frame and with the 6D part re-orthonormalised).

Velocity ``v^{t+1}`` (the paper's "target velocity", also our choice of
content): the root's planar velocity expressed in the heading frame of
``s^t`` plus the yaw rate, ``(v_forward, v_left, yaw_rate)`` in m/s and
rad/s, from the finite difference ``s^t -> s^{t+1}``. That matches the
(vx, vy, wz) command of the AMP policy. See :func:`root_velocity`.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from quadgen.models.state_layout import (  # noqa: F401 (the layout is read as st.STATE_DIM, st.JOINTS, ...)
    DEFAULT_NUM_JOINTS,
    JOINTS,
    ROOT_DIM,
    ROOT_POS,
    ROOT_ROT6D,
    STATE_DIM,
    VELOCITY_DIM,
)
from quadgen.utils import rotations as rot


# --------------------------------------------------------------------------- packing
def pack_state(root_pos: Tensor, root_quat_wxyz: Tensor, joint_pos: Tensor) -> Tensor:
    """(..., 3), (..., 4) wxyz, (..., J) -> state (..., 9 + J)."""
    return torch.cat([root_pos, rot.quat_to_6d(root_quat_wxyz), joint_pos], dim=-1)


def unpack_state(s: Tensor) -> tuple[Tensor, Tensor, Tensor]:
    """State (..., 9 + J) -> (root_pos (..., 3), root_quat wxyz (..., 4), joint_pos (..., J)).

    The 6D part is re-orthonormalised by Gram-Schmidt before the conversion,
    so a raw network output is a valid input.
    """
    return s[..., ROOT_POS], rot.sixd_to_quat(s[..., ROOT_ROT6D]), s[..., JOINTS]


def root_matrix(s: Tensor) -> Tensor:
    """Root rotation matrix (..., 3, 3) of a state (Gram-Schmidt of the 6D part)."""
    return rot.sixd_to_matrix(s[..., ROOT_ROT6D])


def orthonormalize_6d(s: Tensor) -> Tensor:
    """Return ``s`` with its 6D part replaced by the nearest valid rotation's 6D."""
    d6 = rot.matrix_to_6d(rot.sixd_to_matrix(s[..., ROOT_ROT6D]))
    return torch.cat([s[..., ROOT_POS], d6, s[..., JOINTS]], dim=-1)


# --------------------------------------------------------------------------- heading frame
def heading_of(s: Tensor) -> Tensor:
    """Yaw (...,) of the body x axis, read from the first 6D column."""
    return torch.atan2(s[..., 4], s[..., 3])


def _rotate_z(v: Tensor, cos: Tensor, sin: Tensor) -> Tensor:
    """Rotate 3-vectors (..., 3) about z by the angle with the given cos/sin (...,)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return torch.stack([cos * x - sin * y, sin * x + cos * y, z], dim=-1)


def relative_state(s: Tensor, frame: Tensor) -> Tensor:
    """Express state ``s`` in the heading frame of state ``frame`` (same layout).

    Position: ``R_yaw^T (p - (x_f, y_f, 0))``; orientation: ``R_yaw^T R`` (the
    two 6D columns rotated, exact and linear); joints unchanged.
    """
    yaw = heading_of(frame)
    c, sn = torch.cos(yaw), -torch.sin(yaw)
    origin = torch.cat([frame[..., 0:2], torch.zeros_like(frame[..., 2:3])], dim=-1)
    pos = _rotate_z(s[..., ROOT_POS] - origin, c, sn)
    col0 = _rotate_z(s[..., 3:6], c, sn)
    col1 = _rotate_z(s[..., 6:9], c, sn)
    return torch.cat([pos, col0, col1, s[..., JOINTS]], dim=-1)


def from_relative(rel: Tensor, frame: Tensor) -> Tensor:
    """Inverse of :func:`relative_state`: heading-frame state -> world state."""
    yaw = heading_of(frame)
    c, sn = torch.cos(yaw), torch.sin(yaw)
    origin = torch.cat([frame[..., 0:2], torch.zeros_like(frame[..., 2:3])], dim=-1)
    pos = _rotate_z(rel[..., ROOT_POS], c, sn) + origin
    col0 = _rotate_z(rel[..., 3:6], c, sn)
    col1 = _rotate_z(rel[..., 6:9], c, sn)
    return torch.cat([pos, col0, col1, rel[..., JOINTS]], dim=-1)


def state_delta(s_t: Tensor, s_next: Tensor) -> Tensor:
    """Heading-frame change of state ``s^t -> s^{t+1}`` (what the CMoE predicts)."""
    return relative_state(s_next, s_t) - relative_state(s_t, s_t)


def apply_delta(s_t: Tensor, delta: Tensor) -> Tensor:
    """``s^{t+1} = s^t + delta`` in the heading frame of ``s^t``, 6D re-orthonormalised."""
    rel_next = orthonormalize_6d(relative_state(s_t, s_t) + delta)
    return from_relative(rel_next, s_t)


def root_velocity(s_t: Tensor, s_next: Tensor, dt: float) -> Tensor:
    """``v^{t+1}`` = (v_forward, v_left, yaw_rate) (..., 3) in the heading frame of ``s^t``."""
    rel = relative_state(s_next, s_t)
    planar = rel[..., 0:2] / dt
    yaw_rate = rot.wrap_angle(heading_of(s_next) - heading_of(s_t)) / dt
    return torch.cat([planar, yaw_rate.unsqueeze(-1)], dim=-1)


def sequence_velocity(states: Tensor, dt: float) -> Tensor:
    """Per-frame ``v^{t}`` (..., T, 3) of a state sequence (..., T, D).

    Row t is the velocity from frame t-1 to t (row 0 repeats row 1), so
    ``v[..., t + 1, :]`` is the velocity that leads from ``s^t`` to ``s^{t+1}``.
    """
    v = root_velocity(states[..., :-1, :], states[..., 1:, :], dt)
    return torch.cat([v[..., :1, :], v], dim=-2)


def joint_velocity(joint_pos: Tensor, dt: float) -> Tensor:
    """Joint angular velocities (..., T, J) by central differences (one-sided at the ends).

    This is the PAE's input (the paper replaces DeepPhase's 3D keypoint
    velocities by joint angular velocities).
    """
    T = joint_pos.shape[-2]
    if T < 2:
        return torch.zeros_like(joint_pos)
    nxt = torch.cat([joint_pos[..., 1:, :], joint_pos[..., -1:, :]], dim=-2)
    prv = torch.cat([joint_pos[..., :1, :], joint_pos[..., :-1, :]], dim=-2)
    span = torch.full((T, 1), 2.0 * dt, dtype=joint_pos.dtype, device=joint_pos.device)
    span[0] = dt
    span[-1] = dt
    return (nxt - prv) / span


def state_positions(s: Tensor, kinematics) -> tuple[Tensor, Tensor]:
    """World link and foot positions of states (..., D) from forward kinematics.

    The kinematics is evaluated in the root frame (identity root pose) and
    the root transform is applied here with the Gram-Schmidt rotation of
    the 6D part, so gradients w.r.t. the 6D never pass through a
    matrix -> quaternion conversion. Returns ``(link_pos (..., L, 3),
    foot_pos (..., 4, 3))``.
    """
    lead = s.shape[:-1]
    zeros = torch.zeros(lead + (3,), dtype=s.dtype, device=s.device)
    ident = torch.zeros(lead + (4,), dtype=s.dtype, device=s.device)
    ident[..., 0] = 1.0
    out = kinematics.forward(zeros, ident, s[..., JOINTS])
    R = root_matrix(s).unsqueeze(-3)  # (..., 1, 3, 3)
    p = s[..., ROOT_POS].unsqueeze(-2)  # (..., 1, 3)

    def to_world(local: Tensor) -> Tensor:
        local = local.to(s.dtype)
        return (R @ local.unsqueeze(-1)).squeeze(-1) + p

    return to_world(out.link_pos), to_world(out.foot_pos)


# --------------------------------------------------------------------------- normaliser
class StateNormalizer(nn.Module):
    """Per-feature mean/std normaliser whose statistics live in the state_dict.

    Users of RSMT (Song et al. 2023), whose networks this project follows for
    the paper's motion generator, most often report missing normalisation
    statistics; here they are buffers of the model, so a checkpoint carries
    them. Features whose std is below ``min_std`` keep std 1 (they are only
    centred), so constant features (e.g. the zero x/y of a heading-frame
    current state) never blow up.
    """

    def __init__(self, dim: int, min_std: float = 1e-4) -> None:
        super().__init__()
        self.dim = int(dim)
        self.min_std = float(min_std)
        self.register_buffer("mean", torch.zeros(self.dim))
        self.register_buffer("std", torch.ones(self.dim))
        self.register_buffer("fitted", torch.tensor(False))

    @torch.no_grad()
    def fit(self, x: Tensor) -> "StateNormalizer":
        """Fit on samples (..., dim); all leading dimensions are pooled."""
        if x.shape[-1] != self.dim:
            raise ValueError(f"StateNormalizer.fit: last dimension is {x.shape[-1]}, expected {self.dim}")
        flat = x.reshape(-1, self.dim).to(self.mean.dtype)
        if flat.shape[0] == 0:
            raise ValueError("StateNormalizer.fit: no samples")
        mean = flat.mean(0)
        std = flat.std(0, unbiased=False)
        std = torch.where(std < self.min_std, torch.ones_like(std), std)
        self.mean.copy_(mean)
        self.std.copy_(std)
        self.fitted.fill_(True)
        return self

    def normalize(self, x: Tensor) -> Tensor:
        return (x - self.mean.to(x.dtype)) / self.std.to(x.dtype)

    def denormalize(self, x: Tensor) -> Tensor:
        return x * self.std.to(x.dtype) + self.mean.to(x.dtype)

    def forward(self, x: Tensor) -> Tensor:
        return self.normalize(x)

    def extra_repr(self) -> str:
        return f"dim={self.dim}, fitted={bool(self.fitted)}"
