"""Robot specifications: limits, gains, standing pose, all from the URDF.

Every number that the URDF holds (joint limits, torques, speeds, masses, toe
radius) is read from the URDF shipped in the ``pybullet_data`` package, so the
spec, the torch FK and both simulators describe one robot. Only what a URDF
cannot say is chosen by the robot's module in the zoo (:mod:`quadgen.robots.zoo`,
one module per robot), with the reason next to it: the missing thigh limit of
the AlienGo, the standing pose, the PD gains. :func:`build_spec` turns such a
description into a :class:`RobotSpec`.

Canonical joint order (``quadgen`` everywhere; index ``3 * leg + part``)::

    index  leg  part   AlienGo / A1 URDF name     Laikago URDF name
    0      FR   hip    FR_hip_joint               FR_hip_motor_2_chassis_joint
    1      FR   thigh  FR_upper_joint             FR_upper_leg_2_hip_motor_joint
    2      FR   calf   FR_lower_joint             FR_lower_leg_2_upper_leg_joint
    3      FL   hip    FL_hip_joint               FL_hip_motor_2_chassis_joint
    4      FL   thigh  FL_upper_joint             FL_upper_leg_2_hip_motor_joint
    5      FL   calf   FL_lower_joint             FL_lower_leg_2_upper_leg_joint
    6      RR   hip    RR_hip_joint               RR_hip_motor_2_chassis_joint
    7      RR   thigh  RR_upper_joint             RR_upper_leg_2_hip_motor_joint
    8      RR   calf   RR_lower_joint             RR_lower_leg_2_upper_leg_joint
    9      RL   hip    RL_hip_joint               RL_hip_motor_2_chassis_joint
    10     RL   thigh  RL_upper_joint             RL_upper_leg_2_hip_motor_joint
    11     RL   calf   RL_lower_joint             RL_lower_leg_2_upper_leg_joint

Feet (toe links, FR, FL, RR, RL): ``{leg}_toe`` for AlienGo and A1,
``toe{leg}`` for Laikago. In all three URDFs the leg joints appear in the
file in this order, but the Laikago's toe joints come after all leg joints (in
the order RL, RR, FL, FR) and PyBullet numbers joints depth-first along the
tree (Laikago toes get indices 3, 7, 11, 15), so links and joints are always
looked up by name, never by position.

Sign conventions differ between the robots and are kept as the URDF defines
them: AlienGo/A1 hips all turn about +x, the Laikago right hips about -x
(``axis 0 0 -1`` in its z-forward trunk frame) and the left ones about +x; on
all robots a positive thigh angle swings the knee backwards and the calf angle
is negative with the knee pointing backwards.

``urdf_base_rotation``: the Laikago URDF trunk ("chassis") frame has x to the
left, y up and z forward. quadgen's body frame is x forward, y left, z up. The
chassis frame is the body frame rotated by euler xyz (90 deg, 0, 90 deg), i.e.
``R_chassis = R_body * R(urdf_base_rotation)``; the quaternion is
(0.5, 0.5, 0.5, 0.5). The motion_imitation Laikago clips store the *chassis*
orientation (that rotation baked in); a reader turns them into body
orientations with ``q_body = q_file * conj(urdf_base_rotation)``. FK, the
MuJoCo and PyBullet helpers apply the rotation themselves, so callers always
pass body orientations. It is the identity for AlienGo and A1.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import pybullet_data
import torch
from torch import Tensor

from quadgen.robots.kinematics import RobotKinematics
from quadgen.robots.urdf import UrdfModel, parse_urdf
from quadgen.robots.zoo import DEFAULT_ROBOT, ROBOT_NAMES, RobotDescription, canonical_name, robot_description
from quadgen.robots.zoo.aliengo import THIGH_LIMITS as ALIENGO_THIGH_LIMITS
from quadgen.utils import rotations as rot
from quadgen.vocabulary import LEG_NAMES

__all__ = [
    "ALIENGO_THIGH_LIMITS",
    "DEFAULT_ROBOT",
    "ROBOT_NAMES",
    "RobotSpec",
    "build_spec",
    "canonical_name",
    "get_kinematics",
    "get_robot",
]

@dataclass(frozen=True, eq=False)
class RobotSpec:
    """Everything about one robot that is not the kinematic tree itself.

    Tensors are float64, shape (12,), canonical joint order. Specs are cached
    and shared: treat the tensors as read-only (``.clone()`` before editing).
    ``standing_height`` is the height of the trunk link origin over the ground
    when the robot holds ``default_joint_pos`` with a level trunk and the lowest
    toe point (centre of a toe sphere, what FK calls ``foot_pos``) at z = 0;
    with the spheres *resting* on z = 0 the trunk is ``foot_radius`` higher,
    see :attr:`ground_standing_height`.
    """

    name: str
    urdf_path: Path
    trunk_link: str
    joint_names: tuple[str, ...]
    foot_links: tuple[str, ...]
    lower: Tensor
    upper: Tensor
    torque_limit: Tensor
    velocity_limit: Tensor
    default_joint_pos: Tensor
    standing_height: float
    kp: float
    kd: float
    mass: float
    foot_radius: float
    urdf_base_rotation: Tensor  # (4,) w, x, y, z
    leg_names: tuple[str, ...] = LEG_NAMES

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def ground_standing_height(self) -> float:
        """Trunk height in the default pose with the toe spheres resting on z = 0."""
        return self.standing_height + self.foot_radius

    def joint_index(self, name: str) -> int:
        return self.joint_names.index(name)


def _data_path(rel: str) -> Path:
    return Path(pybullet_data.getDataPath()) / rel


def _urdf_limits(urdf: UrdfModel, names, attr: str) -> list[float | None]:
    return [getattr(urdf.joint(n), attr) for n in names]


_IDENTITY_Q = (1.0, 0.0, 0.0, 0.0)


def build_spec(robot: RobotDescription) -> RobotSpec:
    """The :class:`RobotSpec` of a zoo description: its choices plus every number its URDF holds.

    ValueError when the URDF and the description disagree (root link, limits
    missing or empty, standing pose outside the limits)."""
    name, trunk = robot.name, robot.trunk_link
    joint_names, foot_links = list(robot.joint_names), list(robot.foot_links)
    urdf = parse_urdf(_data_path(robot.urdf))
    limits = urdf if robot.limits_urdf is None else parse_urdf(_data_path(robot.limits_urdf))
    lower = _urdf_limits(limits, joint_names, "lower")
    upper = _urdf_limits(limits, joint_names, "upper")
    for joint, (lo_q, hi_q) in robot.limit_overrides.items():
        i = joint_names.index(joint)
        lower[i], upper[i] = lo_q, hi_q
    default = list(robot.default_joint_pos)
    if robot.base_euler_xyz is None:
        base_rotation = torch.tensor(_IDENTITY_Q, dtype=torch.float64)
    else:
        base_rotation = rot.canonical(rot.from_euler_xyz(*torch.tensor(robot.base_euler_xyz, dtype=torch.float64)))
    if urdf.root != trunk:
        raise ValueError(f"{urdf.path}: root link is {urdf.root!r}, expected {trunk!r}")
    if any(v is None for v in lower + upper):
        raise ValueError(f"{limits.path}: every actuated joint needs <limit lower upper> (or a limit_overrides entry)")
    t = lambda v: torch.tensor(v, dtype=torch.float64)  # noqa: E731
    lo, hi, q0 = t(lower), t(upper), t(default)
    if not bool((lo < hi).all()):
        raise ValueError(f"{urdf.path}: lower >= upper for some joint: {lower} / {upper}")
    if not bool(((q0 >= lo) & (q0 <= hi)).all()):
        raise ValueError(f"{name}: default_joint_pos {default} outside the limits")
    effort = _urdf_limits(urdf, joint_names, "effort")
    velocity = _urdf_limits(urdf, joint_names, "velocity")
    if any(v is None for v in effort + velocity):
        raise ValueError(f"{urdf.path}: every actuated joint needs <limit effort velocity>")
    kin = RobotKinematics(urdf, joint_names, foot_links, base_rotation)
    toes = kin.foot_positions_base(q0)
    # the lowest toe: with unequal front and rear legs no toe starts inside the ground
    standing_height = float(-toes[:, 2].min())
    radius = min(urdf.sphere_radius(f) for f in foot_links)
    return RobotSpec(
        name=name, urdf_path=urdf.path, trunk_link=trunk,
        joint_names=tuple(joint_names), foot_links=tuple(foot_links),
        lower=lo, upper=hi, torque_limit=t(effort), velocity_limit=t(velocity),
        default_joint_pos=q0, standing_height=standing_height, kp=robot.kp, kd=robot.kd,
        mass=urdf.total_mass, foot_radius=radius, urdf_base_rotation=base_rotation,
    )


@functools.lru_cache(maxsize=None)
def _cached_robot(key: str) -> RobotSpec:
    return build_spec(robot_description(key))


def get_robot(name: str = DEFAULT_ROBOT) -> RobotSpec:
    """Spec of a robot of the zoo ('aliengo' default, 'a1', 'laikago'; case-insensitive).

    Cached: every call for one robot returns the same object."""
    return _cached_robot(canonical_name(name))


@functools.lru_cache(maxsize=None)
def _cached_kinematics(key: str) -> RobotKinematics:
    return RobotKinematics.from_spec(get_robot(key))


def get_kinematics(name: str = DEFAULT_ROBOT) -> RobotKinematics:
    """Cached :class:`~quadgen.robots.kinematics.RobotKinematics` of a robot known to :func:`get_robot`
    (same object on every call; ValueError for unknown names)."""
    return _cached_kinematics(canonical_name(name))
