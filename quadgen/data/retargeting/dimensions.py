"""Dog and robot dimensions, and the retarget scale between them (step 2 of :mod:`quadgen.data.retarget`).

The dog's dimensions are measured on the AI4Animation takes (the skeleton has constant bone
lengths); the robot's come from its kinematics in the zero pose.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from quadgen.robots.spec import get_kinematics, get_robot

from quadgen.data.config import DOG_BODY_LENGTH, DOG_HIP_HEIGHT, DOG_LEG_LENGTH  # noqa: F401 (measured, importable from here too)


def robot_dimensions(robot: str) -> dict[str, Any]:
    """Leg roots (thigh joints, (4, 3) body frame), body and leg length of a robot."""
    spec = get_robot(robot)
    kin = get_kinematics(robot)
    pts, _ = kin.joint_axes_zero()
    thigh = pts.reshape(4, 3, 3)[:, 1].clone()
    toe0 = kin.foot_positions_base(torch.zeros(12, dtype=torch.float64))
    leg_root = toe0.clone()
    leg_root[:, 2] = thigh[:, 2]  # above the zero-pose toe, at thigh-joint height
    body_length = float(0.5 * ((leg_root[0, 0] + leg_root[1, 0]) - (leg_root[2, 0] + leg_root[3, 0])))
    leg_length = float((leg_root[:, 2] - toe0[:, 2]).mean())
    return {"spec": spec, "leg_root": leg_root, "body_length": body_length, "leg_length": leg_length}


def scale_factor(scale: float | str, dims: dict[str, Any], dog_body_length: float, dog_leg_length: float) -> float:
    """The factor every keypoint is scaled by: ``scale`` ('body_length', 'leg_length' or a number)
    for the robot of ``dims`` (:func:`robot_dimensions`)."""
    if isinstance(scale, (int, float)) and not isinstance(scale, bool):
        s = float(scale)
    elif scale == "body_length":
        s = dims["body_length"] / dog_body_length
    elif scale == "leg_length":
        s = dims["leg_length"] / dog_leg_length
    else:
        raise ValueError(f"RetargetConfig.scale must be 'body_length', 'leg_length' or a number, got {scale!r}")
    if not (s > 0 and math.isfinite(s)):
        raise ValueError(f"retarget scale must be positive and finite, got {s}")
    return s
