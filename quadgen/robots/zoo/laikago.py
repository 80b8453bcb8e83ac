"""Unitree Laikago: quadgen reads its clips but does not control it.

URDF: ``pybullet_data/laikago/laikago_toes.urdf`` (limits from its sibling
``laikago_toes_limits.urdf``). Clips: ``motion_imitation_laikago``
(google-research/motion_imitation, Peng et al. 2020).

The Laikago URDF trunk ("chassis") frame has x to the left, y up and z
forward: it is quadgen's body frame rotated by euler xyz (90 deg, 0, 90 deg),
see :mod:`quadgen.robots.spec`.
"""

from __future__ import annotations

import math

from quadgen.robots.zoo.description import ClipFolder, RobotDescription
from quadgen.vocabulary import LEG_NAMES

ROBOT = RobotDescription(
    name="laikago",
    urdf="laikago/laikago_toes.urdf",
    # laikago_toes.urdf has only continuous joints; its sibling
    # laikago_toes_limits.urdf (same package, same geometry) gives the limits.
    limits_urdf="laikago/laikago_toes_limits.urdf",
    trunk_link="chassis",
    joint_names=tuple(
        f"{leg}_{joint}" for leg in LEG_NAMES
        for joint in ("hip_motor_2_chassis_joint", "upper_leg_2_hip_motor_joint", "lower_leg_2_upper_leg_joint")
    ),
    foot_links=tuple(f"toe{leg}" for leg in LEG_NAMES),
    # Rounded mean pose of the motion_imitation dog_trot / dog_pace clips,
    # hips zeroed for symmetry (0.39 m to the toe centres, as in those
    # clips). motion_imitation's own reset pose is (0, 0.07, -0.59) in
    # URDF angles (motor angles (0, 0.67, -1.25) plus its joint offsets).
    default_joint_pos=(0.0, 0.1, -0.85) * 4,
    # motion_imitation's Laikago PD gains (Peng et al. 2020, "Learning
    # Agile Robotic Locomotion Skills by Imitating Animals"): Kp 220,
    # Kd 2.0 (0.3 on the abduction joints). quadgen only reads Laikago
    # clips; it does not control this robot.
    kp=220.0,
    kd=2.0,
    base_euler_xyz=(math.pi / 2, 0.0, math.pi / 2),
    # Retargeted mocap, like the AlienGo data: thresholds of the AlienGo.
    contact={"height_threshold": 0.035, "speed_threshold": 0.8},
    clip_folders=(ClipFolder("motion_imitation_laikago"),),
    controlled=False,
)
