"""The simulator-independent robot state every environment term reads.

A backend (MuJoCo, PyBullet) reads its physics into one :class:`RobotState`
of batched float32 tensors after each policy step; observations, rewards,
terminations and evaluation metrics are functions of this state only, so a
policy sees the same semantics in every simulator.

Frames: ``*_w`` world (z up), ``*_b`` the trunk frame. Quaternions (w, x, y,
z) of the trunk *link* frame (the FK's root, MuJoCo's free joint; PyBullet's
inertial-frame offset is removed by the backend). Joint order canonical
(FR, FL, RR, RL x hip, thigh, calf).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import torch
from torch import Tensor

from quadgen.utils import rotations as rot

_GRAVITY_DIR = (0.0, 0.0, -1.0)


@dataclass
class RobotState:
    base_pos_w: Tensor  # (N, 3) trunk link origin
    base_quat_w: Tensor  # (N, 4) w, x, y, z
    base_lin_vel_w: Tensor  # (N, 3)
    base_ang_vel_w: Tensor  # (N, 3)
    joint_pos: Tensor  # (N, 12)
    joint_vel: Tensor  # (N, 12)
    joint_torque: Tensor  # (N, 12) applied torque, mean over the physics substeps of the last policy step
    foot_pos_w: Tensor  # (N, 4, 3) toe centres (FK ``foot_pos``)
    foot_contact: Tensor  # (N, 4) bool, toe touching the ground
    body_contact: Tensor  # (N,) bool, trunk, hip or thigh touching the ground

    @property
    def num_envs(self) -> int:
        return int(self.base_pos_w.shape[0])

    @property
    def base_lin_vel_b(self) -> Tensor:
        return rot.rotate_inverse(self.base_quat_w, self.base_lin_vel_w)

    @property
    def base_ang_vel_b(self) -> Tensor:
        return rot.rotate_inverse(self.base_quat_w, self.base_ang_vel_w)

    @property
    def projected_gravity(self) -> Tensor:
        g = torch.tensor(_GRAVITY_DIR, dtype=self.base_quat_w.dtype, device=self.base_quat_w.device)
        return rot.rotate_inverse(self.base_quat_w, g.expand_as(self.base_lin_vel_w))

    @property
    def foot_pos_b(self) -> Tensor:
        rel = self.foot_pos_w - self.base_pos_w.unsqueeze(1)
        return rot.rotate_inverse(self.base_quat_w.unsqueeze(1).expand(-1, rel.shape[1], -1), rel)

    @property
    def base_height(self) -> Tensor:
        """(N,) trunk origin above the flat ground z = 0."""
        return self.base_pos_w[:, 2]

    def index(self, env_ids: Tensor) -> "RobotState":
        return RobotState(**{f.name: getattr(self, f.name)[env_ids] for f in fields(self)})

    def clone(self) -> "RobotState":
        return RobotState(**{f.name: getattr(self, f.name).clone() for f in fields(self)})


@dataclass
class ReferenceState:
    """Batched full states drawn from motion data, for reference state
    initialisation. World frame, trunk link pose, like :class:`RobotState`."""

    base_pos_w: Tensor  # (N, 3)
    base_quat_w: Tensor  # (N, 4)
    base_lin_vel_w: Tensor  # (N, 3)
    base_ang_vel_w: Tensor  # (N, 3)
    joint_pos: Tensor  # (N, 12)
    joint_vel: Tensor  # (N, 12)
