"""Robots: specs, URDF parsing, torch FK, leg IK, MuJoCo and PyBullet builders.

Import the modules themselves: ``from quadgen.robots.spec import get_robot, get_kinematics``,
``from quadgen.robots.ik import solve_leg_ik``. The package imports nothing, so that the robot
registry (:mod:`quadgen.robots.zoo`, plain data the profile schema reads) loads without torch,
and importing quadgen does not load PyBullet (``quadgen.robots.mujoco_model`` and
``quadgen.robots.pybullet_body`` hold the simulator helpers). Each robot is one module of
:mod:`quadgen.robots.zoo` (asset, constants, contact thresholds, clip folders);
:func:`quadgen.robots.spec.get_robot` builds its spec from it.
"""
