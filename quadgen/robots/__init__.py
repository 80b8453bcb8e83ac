"""Robots: specs, URDF parsing, torch FK, leg IK, MuJoCo and PyBullet builders.

``from quadgen.robots import get_robot, get_kinematics, solve_leg_ik`` is the
usual entry point. The simulator helpers live in
``quadgen.robots.mujoco_model`` and ``quadgen.robots.pybullet_body`` and are
not imported here, so that importing quadgen does not load PyBullet. Each
robot is one module of :mod:`quadgen.robots.zoo` (asset, constants, contact
thresholds, clip folders); :func:`get_robot` builds its spec from it.
"""

from quadgen.robots.ik import solve_leg_ik
from quadgen.robots.kinematics import FKResult, RobotKinematics
from quadgen.robots.spec import (
    DEFAULT_ROBOT,
    ROBOT_NAMES,
    RobotSpec,
    get_kinematics,
    get_robot,
)
from quadgen.robots.urdf import UrdfJoint, UrdfLink, UrdfModel, parse_urdf
from quadgen.vocabulary import LEG_NAMES, PART_NAMES

__all__ = [
    "DEFAULT_ROBOT",
    "FKResult",
    "LEG_NAMES",
    "PART_NAMES",
    "ROBOT_NAMES",
    "RobotKinematics",
    "RobotSpec",
    "UrdfJoint",
    "UrdfLink",
    "UrdfModel",
    "get_kinematics",
    "get_robot",
    "parse_urdf",
    "solve_leg_ik",
]
