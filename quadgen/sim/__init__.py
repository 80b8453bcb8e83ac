"""Simulation: robot state, observations, backends and the locomotion environment.

Heavy modules (MuJoCo, rsl_rl) load on first use of their names.
"""

from quadgen.sim.config import (CommandConfig, EnvConfig, InitConfig, RandomizationConfig, RewardConfig,
                                TerminationConfig)
from quadgen.sim.state import ReferenceState, RobotState

__all__ = [
    "CommandConfig", "EnvConfig", "InitConfig", "RandomizationConfig", "RewardConfig", "TerminationConfig",
    "ReferenceState", "RobotState", "LocomotionEnv", "MujocoBackend",  # noqa: F822 (module __getattr__ below)
]


def __getattr__(name):
    if name == "LocomotionEnv":
        from quadgen.sim.env import LocomotionEnv

        return LocomotionEnv
    if name == "MujocoBackend":
        from quadgen.sim.mujoco_backend import MujocoBackend

        return MujocoBackend
    raise AttributeError(f"module 'quadgen.sim' has no attribute {name!r}")
