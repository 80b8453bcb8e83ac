"""Robot specifications: limits, gains, standing pose, all from the URDF.

Every number that the URDF holds (joint limits, torques, speeds, masses, toe
radius) is read from the URDF shipped in the ``pybullet_data`` package, so the
spec, the torch FK and both simulators describe one robot. Only what a URDF
cannot say is chosen here, with the reason next to it: the missing thigh limit
of the AlienGo, the standing pose, the PD gains.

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
import math
from dataclasses import dataclass
from pathlib import Path

import pybullet_data
import torch
from torch import Tensor

from quadgen.robots.kinematics import RobotKinematics
from quadgen.robots.urdf import UrdfModel, parse_urdf
from quadgen.utils import rotations as rot
from quadgen.vocabulary import LEG_NAMES

ROBOT_NAMES: tuple[str, ...] = ("aliengo", "a1", "laikago")
DEFAULT_ROBOT = "aliengo"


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


def _finish(
    name: str,
    urdf: UrdfModel,
    trunk: str,
    joint_names: list[str],
    foot_links: list[str],
    lower: list[float],
    upper: list[float],
    default: list[float],
    kp: float,
    kd: float,
    base_rotation: Tensor,
) -> RobotSpec:
    if urdf.root != trunk:
        raise ValueError(f"{urdf.path}: root link is {urdf.root!r}, expected {trunk!r}")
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
        default_joint_pos=q0, standing_height=standing_height, kp=kp, kd=kd,
        mass=urdf.total_mass, foot_radius=radius, urdf_base_rotation=base_rotation,
    )


_IDENTITY_Q = (1.0, 0.0, 0.0, 0.0)

#: (hip, thigh, calf) per leg in the order FR, FL, RR, RL: legged_gym's A1
#: default_joint_angles (thigh 0.8 front, 1.0 rear; calf -1.5).
STANDING_POSE = [0.0, 0.8, -1.5] * 2 + [0.0, 1.0, -1.5] * 2

# AlienGo thigh limit. The URDF makes the thigh 'continuous'. Unitree's own
# description package (unitree_ros, robots/aliengo_description/xacro/const.xacro)
# documents the hardware range as -120 deg .. +240 deg, the same +240 deg upper
# end that the A1 URDF carries (4.18879 rad). We use that documented range:
# the motor can turn that far before the thigh strikes the trunk/hip housing,
# and it contains every thigh angle of normal locomotion with ample margin
# (the AMP and arclab clips reach -0.52 .. 1.59 rad, a gallop stays well inside
# -1 .. 2.5 rad). Note it is 2 pi wide, so every thigh angle has exactly one
# representative inside it; IK wraps into it.
ALIENGO_THIGH_LIMITS = (-120.0 * math.pi / 180.0, 240.0 * math.pi / 180.0)


def _aliengo() -> RobotSpec:
    urdf = parse_urdf(_data_path("aliengo/aliengo.urdf"))
    names = [f"{leg}_{part}_joint" for leg in LEG_NAMES for part in ("hip", "upper", "lower")]
    lower = _urdf_limits(urdf, names, "lower")
    upper = _urdf_limits(urdf, names, "upper")
    for i in range(1, 12, 3):
        lower[i], upper[i] = ALIENGO_THIGH_LIMITS
    return _finish(
        "aliengo", urdf, "trunk", names, [f"{leg}_toe" for leg in LEG_NAMES], lower, upper,
        # Standing pose (hip, thigh, calf): legged_gym's A1 stance (Rudin et
        # al. 2022, a1_config.py: thigh 0.8 in front, 1.0 behind, calf -1.5)
        # on the geometrically similar 0.25 m + 0.25 m AlienGo leg. The rear
        # thigh 1.0 puts the rear toes under the hips' load line: with 0.8 on
        # all legs the trunk held at Kp 40 sagged 10 cm nose-up until the rear
        # thighs touched the ground (and PyBullet tipped over after 3-4 s);
        # with 1.0 behind it stays level (tests/sim/test_default_pose.py).
        # (The AlienGo clips crouch more: mean thigh ~1.0, calf ~-1.9.)
        STANDING_POSE,
        # PD gains of the AlienGo AMP setups (REFERENCE.md section 3).
        kp=40.0, kd=1.2,
        base_rotation=torch.tensor(_IDENTITY_Q, dtype=torch.float64),
    )


def _a1() -> RobotSpec:
    urdf = parse_urdf(_data_path("a1/a1.urdf"))
    names = [f"{leg}_{part}_joint" for leg in LEG_NAMES for part in ("hip", "upper", "lower")]
    return _finish(
        "a1", urdf, "trunk", names, [f"{leg}_toe" for leg in LEG_NAMES],
        _urdf_limits(urdf, names, "lower"), _urdf_limits(urdf, names, "upper"),
        # legged_gym's A1 stance, rear thighs 1.0 as for the AlienGo.
        STANDING_POSE,
        # Kp 20, Kd 0.5: the A1 gains of legged_gym (Rudin et al. 2022,
        # "Learning to Walk in Minutes Using Massively Parallel Deep RL"),
        # half the AlienGo's for a robot of about 60 % of its mass and torque.
        kp=20.0, kd=0.5,
        base_rotation=torch.tensor(_IDENTITY_Q, dtype=torch.float64),
    )


def _laikago() -> RobotSpec:
    urdf = parse_urdf(_data_path("laikago/laikago_toes.urdf"))
    names = [
        f"{leg}_{j}" for leg in LEG_NAMES
        for j in ("hip_motor_2_chassis_joint", "upper_leg_2_hip_motor_joint", "lower_leg_2_upper_leg_joint")
    ]
    # laikago_toes.urdf has only continuous joints; its sibling
    # laikago_toes_limits.urdf (same package, same geometry) gives the limits.
    limits = parse_urdf(_data_path("laikago/laikago_toes_limits.urdf"))
    base = rot.from_euler_xyz(*torch.tensor([math.pi / 2, 0.0, math.pi / 2], dtype=torch.float64))
    return _finish(
        "laikago", urdf, "chassis", names, [f"toe{leg}" for leg in LEG_NAMES],
        _urdf_limits(limits, names, "lower"), _urdf_limits(limits, names, "upper"),
        # Rounded mean pose of the motion_imitation dog_trot / dog_pace clips,
        # hips zeroed for symmetry (0.39 m to the toe centres, as in those
        # clips). motion_imitation's own reset pose is (0, 0.07, -0.59) in
        # URDF angles (motor angles (0, 0.67, -1.25) plus its joint offsets).
        [0.0, 0.1, -0.85] * 4,
        # motion_imitation's Laikago PD gains (Peng et al. 2020, "Learning
        # Agile Robotic Locomotion Skills by Imitating Animals"): Kp 220,
        # Kd 2.0 (0.3 on the abduction joints). quadgen only reads Laikago
        # clips; it does not control this robot.
        kp=220.0, kd=2.0,
        base_rotation=rot.canonical(base),
    )


_BUILDERS = {"aliengo": _aliengo, "a1": _a1, "laikago": _laikago}


def canonical_name(name: str) -> str:
    """Lower-cased known robot name; ValueError listing the known ones otherwise."""
    key = name.lower() if isinstance(name, str) else name
    if key not in _BUILDERS:
        raise ValueError(f"unknown robot {name!r}; known robots: {', '.join(ROBOT_NAMES)}")
    return key


@functools.lru_cache(maxsize=None)
def _cached_robot(key: str) -> RobotSpec:
    return _BUILDERS[key]()


def get_robot(name: str = DEFAULT_ROBOT) -> RobotSpec:
    """Spec of a known robot ('aliengo' default, 'a1', 'laikago'; case-insensitive).

    Cached: every call for one robot returns the same object."""
    return _cached_robot(canonical_name(name))


@functools.lru_cache(maxsize=None)
def _cached_kinematics(key: str) -> RobotKinematics:
    return RobotKinematics.from_spec(get_robot(key))


def get_kinematics(name: str = "aliengo") -> RobotKinematics:
    """Cached :class:`~quadgen.robots.kinematics.RobotKinematics` of a robot known to :func:`get_robot`
    (same object on every call; ValueError for unknown names)."""
    return _cached_kinematics(canonical_name(name))
