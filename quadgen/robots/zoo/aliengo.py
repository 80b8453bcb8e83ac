"""Unitree AlienGo: the robot of the paper's AMP experiments (the default robot).

URDF: ``pybullet_data/aliengo/aliengo.urdf``. Clips: ``arclab_aliengo``
(arclab-hku/Imitation_from_video, extracted from monocular video).
"""

from __future__ import annotations

import math

from quadgen.robots.zoo.description import LEGGED_GYM_STANDING_POSE, ClipFolder, RobotDescription
from quadgen.vocabulary import LEG_NAMES

JOINT_NAMES = tuple(f"{leg}_{part}_joint" for leg in LEG_NAMES for part in ("hip", "upper", "lower"))

# AlienGo thigh limit. The URDF makes the thigh 'continuous'. Unitree's own
# description package (unitree_ros, robots/aliengo_description/xacro/const.xacro)
# documents the hardware range as -120 deg .. +240 deg, the same +240 deg upper
# end that the A1 URDF carries (4.18879 rad). We use that documented range:
# the motor can turn that far before the thigh strikes the trunk/hip housing,
# and it contains every thigh angle of normal locomotion with ample margin
# (the AMP and arclab clips reach -0.52 .. 1.59 rad, a gallop stays well inside
# -1 .. 2.5 rad). Note it is 2 pi wide, so every thigh angle has exactly one
# representative inside it; IK wraps into it.
THIGH_LIMITS = (-120.0 * math.pi / 180.0, 240.0 * math.pi / 180.0)

ROBOT = RobotDescription(
    name="aliengo",
    urdf="aliengo/aliengo.urdf",
    trunk_link="trunk",
    joint_names=JOINT_NAMES,
    foot_links=tuple(f"{leg}_toe" for leg in LEG_NAMES),
    limit_overrides={f"{leg}_upper_joint": THIGH_LIMITS for leg in LEG_NAMES},
    # Standing pose (hip, thigh, calf): legged_gym's A1 stance (Rudin et al.
    # 2022, a1_config.py: thigh 0.8 in front, 1.0 behind, calf -1.5) on the
    # geometrically similar 0.25 m + 0.25 m AlienGo leg. The rear thigh 1.0
    # puts the rear toes under the hips' load line: with 0.8 on all legs the
    # trunk held at Kp 40 sagged 10 cm nose-up until the rear thighs touched
    # the ground (and PyBullet tipped over after 3-4 s); with 1.0 behind it
    # stays level (tests/sim/test_default_pose.py). (The AlienGo clips crouch
    # more: mean thigh ~1.0, calf ~-1.9.)
    default_joint_pos=LEGGED_GYM_STANDING_POSE,
    # PD gains of the AlienGo AMP setups (REFERENCE.md section 3).
    kp=40.0,
    kd=1.2,
    # Retargeted AlienGo data hovers and slides a little more than the clean A1 clips.
    contact={"height_threshold": 0.035, "speed_threshold": 0.8},
    clip_folders=(
        # Extracted from monocular video: the trunk sits too low and tilted
        # (one toe 3-9 cm under the others' level all the time) and the stance
        # toes slide at 0.2-1.5 m/s, so contacts there come from each foot's
        # own height range only, without a speed test, and a leg whose
        # trunk-frame toe height stays 5 cm above the others' is held up.
        ClipFolder(
            "arclab_aliengo",
            contact={
                "height_threshold": 0.03, "speed_threshold": None, "ground": "foot",
                "ground_quantile": 0.05, "tuck_margin": 0.05,
            },
        ),
    ),
    controlled=True,
)
