"""Unitree A1: the second robot quadgen trains for (``data.robot: a1``).

URDF: ``pybullet_data/a1/a1.urdf``. Clips: ``amp_a1`` (AMP_for_hardware's A1
clips, retargeted from the AI4Animation dog mocap).
"""

from __future__ import annotations

from quadgen.robots.zoo.description import LEGGED_GYM_STANDING_POSE, ClipFolder, RobotDescription
from quadgen.vocabulary import LEG_NAMES

ROBOT = RobotDescription(
    name="a1",
    urdf="a1/a1.urdf",
    trunk_link="trunk",
    joint_names=tuple(f"{leg}_{part}_joint" for leg in LEG_NAMES for part in ("hip", "upper", "lower")),
    foot_links=tuple(f"{leg}_toe" for leg in LEG_NAMES),
    # legged_gym's A1 stance, rear thighs 1.0 as for the AlienGo.
    default_joint_pos=LEGGED_GYM_STANDING_POSE,
    # Kp 20, Kd 0.5: the A1 gains of legged_gym (Rudin et al. 2022,
    # "Learning to Walk in Minutes Using Massively Parallel Deep RL"),
    # half the AlienGo's for a robot of about 60 % of its mass and torque.
    kp=20.0,
    kd=0.5,
    # The A1 clips are clean: stance toes within 1 cm of the ground, stance toe
    # speed < 0.4 m/s, swing > 1 m/s.
    contact={"height_threshold": 0.025, "speed_threshold": 0.6},
    clip_folders=(ClipFolder("amp_a1"),),
    controlled=True,
)
