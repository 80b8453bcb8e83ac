"""What one robot module of the zoo declares: :class:`RobotDescription`.

A description holds only what a URDF cannot say (which URDF, the standing
pose, the PD gains, a missing limit) and what quadgen knows about the robot's
data (its clip folders, its contact thresholds). Every number the URDF does
hold (limits, torques, speeds, masses, toe radius) is read from it by
:func:`quadgen.robots.spec.build_spec`, so the spec, the torch FK and both
simulators describe one robot. The layout follows mjlab's asset zoo
(``mjlab/asset_zoo/robots/<robot>/<robot>_constants.py``): one module per robot.

A leaf of :mod:`quadgen.robots`: it imports nothing of quadgen.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class ClipFolder:
    """A top-level folder of the data directory whose clips are this robot's own motion.

    ``contact``: keyword arguments of :class:`quadgen.data.gait.ContactConfig`
    that replace the robot's :attr:`RobotDescription.contact` for clips of this
    folder (None: the robot's thresholds apply).
    """

    folder: str
    contact: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class RobotDescription:
    """One robot of the zoo, as its module declares it.

    ``urdf`` (and ``limits_urdf``, a sibling URDF read for the joint limits
    only, None: ``urdf`` itself) are paths inside the ``pybullet_data``
    package. ``joint_names`` in the canonical order (``3 * leg + part``, legs
    FR, FL, RR, RL; parts hip, thigh, calf), ``foot_links`` in leg order.
    ``limit_overrides``: joint name -> (lower, upper) in rad, replacing the
    URDF's limits of that joint. ``default_joint_pos``: the standing pose, 12
    angles in rad. ``kp`` (N m / rad), ``kd`` (N m s / rad): PD gains.
    ``base_euler_xyz``: the URDF trunk frame relative to quadgen's body frame
    (x forward, y left, z up) as euler xyz angles in rad; None: the identity.
    ``contact``: keyword arguments of :class:`quadgen.data.gait.ContactConfig`
    for this robot's clips. ``clip_folders``: the data folders of its own clips.
    ``controlled``: quadgen builds a dataset and trains and evaluates policies
    for it (``data.robot`` accepts it); otherwise its clips are only read.
    """

    name: str
    urdf: str
    trunk_link: str
    joint_names: tuple[str, ...]
    foot_links: tuple[str, ...]
    default_joint_pos: tuple[float, ...]
    kp: float
    kd: float
    contact: Mapping[str, Any]
    clip_folders: tuple[ClipFolder, ...]
    controlled: bool
    limits_urdf: str | None = None
    limit_overrides: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    base_euler_xyz: tuple[float, float, float] | None = None


#: (hip, thigh, calf) per leg in the order FR, FL, RR, RL: legged_gym's A1
#: default_joint_angles (Rudin et al. 2022, a1_config.py: thigh 0.8 front, 1.0
#: rear; calf -1.5), shared by the AlienGo and the A1.
LEGGED_GYM_STANDING_POSE: tuple[float, ...] = (0.0, 0.8, -1.5) * 2 + (0.0, 1.0, -1.5) * 2
