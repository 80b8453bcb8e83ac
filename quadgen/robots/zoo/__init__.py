"""The robot zoo: one module per robot, and the registry the rest of quadgen reads.

Each robot module (``aliengo``, ``a1``, ``laikago``) declares one
:class:`~quadgen.robots.zoo.description.RobotDescription` named ``ROBOT``: its
asset (URDF inside ``pybullet_data``), constants (joint and foot names, the
limits the URDF lacks, standing pose, PD gains), contact thresholds and clip
folders. :func:`quadgen.robots.get_robot` builds the spec from it; the gait
labeller (contact thresholds), the data pipeline (clip folders), the config
schema and the command line (``data.robot`` choices) read this registry.

To add a robot: write its module here and import it in the tuple below
(imported by name, not discovered, so that a stage's code fingerprint,
the import closure of its entry point, covers every robot module); its test
is ``tests/robots/test_robot_zoo.py``.
"""

from __future__ import annotations

from quadgen.robots.zoo import a1, aliengo, laikago
from quadgen.robots.zoo.description import ClipFolder, RobotDescription

DEFAULT_ROBOT = "aliengo"

#: every robot of the zoo by name, the default robot first.
ROBOTS: dict[str, RobotDescription] = {m.ROBOT.name: m.ROBOT for m in (aliengo, a1, laikago)}
ROBOT_NAMES: tuple[str, ...] = tuple(ROBOTS)
#: the robots quadgen builds datasets and trains policies for (the choices of ``data.robot``).
CONTROLLED_ROBOTS: tuple[str, ...] = tuple(n for n, r in ROBOTS.items() if r.controlled)


def canonical_name(name: str) -> str:
    """Lower-cased known robot name; ValueError listing the known ones otherwise."""
    key = name.lower() if isinstance(name, str) else name
    if key not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; known robots: {', '.join(ROBOT_NAMES)}")
    return key


def robot_description(name: str) -> RobotDescription:
    """The zoo entry of a robot (case-insensitive; ValueError for unknown names)."""
    return ROBOTS[canonical_name(name)]


def clip_folders(name: str) -> tuple[str, ...]:
    """The data folders holding a robot's own clips, e.g. ``('amp_a1',)`` for the A1."""
    return tuple(f.folder for f in robot_description(name).clip_folders)


def robot_of_folder() -> dict[str, str]:
    """Clip folder -> the robot whose motion it holds, over the whole zoo."""
    return {f.folder: r.name for r in ROBOTS.values() for f in r.clip_folders}


__all__ = [
    "CONTROLLED_ROBOTS",
    "DEFAULT_ROBOT",
    "ROBOTS",
    "ROBOT_NAMES",
    "ClipFolder",
    "RobotDescription",
    "canonical_name",
    "clip_folders",
    "robot_description",
    "robot_of_folder",
]
