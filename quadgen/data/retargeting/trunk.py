"""The take's heading turn and the trunk frame (steps 1 and 3 of :mod:`quadgen.data.retarget`).

Keypoints (T, 27, 3) of :mod:`quadgen.data.formats.dog_keypoints`: hips 16 (left) and 20
(right), shoulders (scapulae) 6 (left) and 11 (right), pelvis and neck on the spine.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from quadgen.data.formats.dog_keypoints import NECK, PELVIS


def rot_z(angle: float) -> Tensor:
    """(3, 3) rotation about world z by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)


def trunk_axes(p: Tensor, root_position: str, forward: str) -> tuple[Tensor, Tensor, Tensor]:
    """Raw (unnormalised) centre, forward and left vectors of the trunk, (T, 3) each.

    ``root_position`` 'limbs' (midway between hip and shoulder centres) or 'spine' (midway between
    pelvis and neck); ``forward`` 'limbs' (hip centre -> shoulder centre) or 'spine' (pelvis -> neck).
    """
    hip_c = 0.5 * (p[:, 16] + p[:, 20])
    sh_c = 0.5 * (p[:, 6] + p[:, 11])
    if root_position == "limbs":
        centre = 0.5 * (hip_c + sh_c)
    elif root_position == "spine":
        centre = 0.5 * (p[:, PELVIS] + p[:, NECK])
    else:
        raise ValueError(f"RetargetConfig.root_position must be 'limbs' or 'spine', got {root_position!r}")
    if forward == "limbs":
        fwd = sh_c - hip_c
    elif forward == "spine":
        fwd = p[:, NECK] - p[:, PELVIS]
    else:
        raise ValueError(f"RetargetConfig.forward must be 'limbs' or 'spine', got {forward!r}")
    left = (p[:, 6] - p[:, 11]) + (p[:, 16] - p[:, 20])
    return centre, fwd, left


def heading_turn(p: Tensor, fps: float, heading: float | str, root_position: str, forward: str) -> float:
    """Turn about z (rad) that brings the take's heading to +x.

    ``heading``: 'travel' (the speed-weighted circular mean of the trunk heading), 'initial' (the
    mean over the first 0.25 s), 'none' (0) or a fixed angle.
    """
    if isinstance(heading, (int, float)) and not isinstance(heading, bool):
        return float(heading)
    if heading == "none":
        return 0.0
    centre, fwd, _ = trunk_axes(p, root_position, forward)
    yaw = torch.atan2(fwd[:, 1], fwd[:, 0])
    if heading == "initial":
        n = min(p.shape[0], max(1, int(round(0.25 * fps))))
        c, s = torch.cos(yaw[:n]).sum(), torch.sin(yaw[:n]).sum()
    elif heading == "travel":
        speed = torch.zeros(p.shape[0], dtype=torch.float64)
        if p.shape[0] > 1:
            v = torch.diff(centre[:, :2], dim=0).norm(dim=-1) * fps
            speed[1:] = v
            speed[0] = v[0]
        w = speed + 1e-3  # a motionless take still gets its mean heading
        c, s = (w * torch.cos(yaw)).sum(), (w * torch.sin(yaw)).sum()
    else:
        raise ValueError(f"RetargetConfig.heading must be 'travel', 'initial', 'none' or an angle, got {heading!r}")
    return -float(torch.atan2(s, c))


def orthonormal_frame(fwd: Tensor, left: Tensor) -> Tensor:
    """Rotation matrices (T, 3, 3) with columns x = forward, y = left, z = up (Gram-Schmidt)."""
    x = fwd / fwd.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    z = torch.linalg.cross(x, left)
    z = z / z.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    y = torch.linalg.cross(z, x)
    return torch.stack([x, y, z], dim=-1)
