"""Whole-body centre of mass of a robot pose, from the URDF's link inertials.

Each link's centre of mass is its ``<inertial><origin>`` point carried by the link's world pose
(forward kinematics of :mod:`quadgen.robots.kinematics`); the robot's is their mass-weighted mean.
The orientation of the inertial frame does not move the point, so ``inertial_rpy`` is not needed.
Batched over any leading dimensions.
"""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.robots.kinematics import RobotKinematics
from quadgen.utils import rotations as rot


def link_inertials(kinematics: RobotKinematics, dtype: torch.dtype = torch.float64) -> tuple[Tensor, Tensor]:
    """Masses (L,) kg and inertial origins (L, 3) in each link's frame, in ``kinematics.link_names`` order."""
    links = [kinematics.urdf.links[name] for name in kinematics.link_names]
    masses = torch.tensor([link.mass for link in links], dtype=dtype)
    origins = torch.tensor([link.inertial_xyz for link in links], dtype=dtype)
    if not float(masses.sum()) > 0:
        raise ValueError(f"{kinematics.urdf.path}: the links have no mass; no centre of mass")
    return masses, origins


def center_of_mass(kinematics: RobotKinematics, root_pos: Tensor, root_quat: Tensor, joint_pos: Tensor) -> Tensor:
    """World centre of mass (..., 3) of poses ``root_pos`` (..., 3), ``root_quat`` (..., 4) wxyz, ``joint_pos`` (..., 12)."""
    fk = kinematics.forward(root_pos, root_quat, joint_pos)
    masses, origins = link_inertials(kinematics, fk.link_pos.dtype)
    link_com = fk.link_pos + rot.rotate(fk.link_quat, origins.expand(fk.link_pos.shape))  # (..., L, 3)
    return (link_com * masses.unsqueeze(-1)).sum(-2) / masses.sum()
