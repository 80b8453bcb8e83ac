"""motion_imitation JSON: the 19-column reference motions of Peng et al. 2020.

One frame: root position (3), root quaternion **(x, y, z, w)** (4), 12 joint
angles already in the canonical leg order FR, FL, RR, RL. The files store
the orientation of the Laikago *URDF trunk link*, whose frame is the body
frame (x forward, z up) turned by the URDF base rotation (euler 90°, 0, 90°):
``q_file = q_body * R_urdf``. quadgen's clips hold the body orientation, so
the reader removes it: ``q_body = q_file * conj(R_urdf)``. Without that, the
heading, the projected gravity and every velocity in the base frame of a
Laikago clip would be expressed along the wrong axes.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.formats.common import (
    DEFAULT_READ,
    ReadOptions,
    build_json_clip,
    load_motion_json,
    normalise_quaternions,
    resolve_robot,
)
from quadgen.robots.spec import get_robot
from quadgen.utils import rotations as rot
from quadgen.vocabulary import LEG_NAMES, PART_NAMES

__all__ = [
    "MI_NUM_COLUMNS",
    "MI_COLUMN_NAMES",
    "LAIKAGO_URDF_BASE_EULER",
    "urdf_base_rotation",
    "read_motion_imitation",
    "mi_clip_from_table",
]

MI_NUM_COLUMNS = 19
MI_COLUMN_NAMES = (
    [f"root_pos_{a}" for a in "xyz"]
    + [f"root_quat_{a}" for a in "xyzw"]
    + [f"{leg}_{part}_pos" for leg in LEG_NAMES for part in PART_NAMES]
)
# Static (extrinsic) x-y-z euler angles of the Laikago URDF base, from the
# motion_imitation retargeting config; used only if the robot spec lacks
# ``urdf_base_rotation``.
LAIKAGO_URDF_BASE_EULER = (0.5 * math.pi, 0.0, 0.5 * math.pi)


def urdf_base_rotation(robot: str) -> Tensor:
    """(4,) wxyz rotation from the body frame to the robot's URDF trunk frame.

    Taken from the robot spec (``get_robot(robot).urdf_base_rotation``) when
    :mod:`quadgen.robots` provides it, so reader and kinematics cannot
    disagree; otherwise the documented Laikago value, identity for others.
    """
    value = getattr(get_robot(robot), "urdf_base_rotation", None)
    if value is None:
        if robot != "laikago":
            return torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=torch.float64)
        angles = torch.tensor(LAIKAGO_URDF_BASE_EULER, dtype=torch.float64)
        return rot.from_euler_xyz(angles[0], angles[1], angles[2])
    return rot.normalize(torch.as_tensor(value, dtype=torch.float64).reshape(4))


def read_motion_imitation(path: str | os.PathLike[str], options: ReadOptions = DEFAULT_READ) -> MotionClip:
    """Read a motion_imitation JSON file (19 values a frame) into a canonical MotionClip."""
    header, table = load_motion_json(path, expected_columns=MI_NUM_COLUMNS, column_names=MI_COLUMN_NAMES)
    return mi_clip_from_table(path, header, table, options)


def mi_clip_from_table(
    path: str | os.PathLike[str], header: dict[str, Any], table: np.ndarray, options: ReadOptions = DEFAULT_READ
) -> MotionClip:
    """Build the clip from an already parsed and validated (T, 19) table."""
    robot = resolve_robot(path, options.robot)
    frames = torch.from_numpy(table)
    q_file = normalise_quaternions(path, rot.xyzw_to_wxyz(frames[:, 3:7]))
    base_rot = urdf_base_rotation(robot)
    q_body = rot.multiply(q_file, rot.conjugate(base_rot).expand_as(q_file))
    meta = {
        "format": "motion_imitation",
        "mi_header": dict(header),
        "urdf_base_rotation_removed": base_rot.tolist(),
    }
    # a motion_imitation file stores no quadgen metadata: name, source and licence come from the path
    return build_json_clip(
        path,
        frames,
        options,
        {},
        robot=robot,
        fps=1.0 / float(header["FrameDuration"]),
        root_quat=q_body,
        joint_pos=frames[:, 7:19].clone(),
        meta=meta,
    )
