"""What an environment needs from a physics simulator.

:class:`quadgen.sim.env.LocomotionEnv` holds everything that is the task
(commands, observations, rewards, terminations, randomisation); a backend
holds only physics: N robots on flat ground, joint PD control *inside* the
simulator at the physics rate with torque limits, state read back as a
:class:`~quadgen.sim.state.RobotState`. MuJoCo (:mod:`quadgen.sim.mujoco_backend`)
batches all robots; PyBullet (:mod:`quadgen.sim.pybullet_backend`) is used
for cross-simulator evaluation.

The PD law is the same in both: ``tau = clip(kp (q* - q) - kd qdot, -tau_max, tau_max)``,
evaluated every physics step with the policy's joint targets ``q*`` held for
``decimation`` steps.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from torch import Tensor

from quadgen.sim.state import ReferenceState, RobotState
from quadgen.vocabulary import BODY_PARTS

__all__ = ["BODY_PARTS", "ReferenceSampler", "SimBackend"]


@runtime_checkable
class SimBackend(Protocol):
    robot: str
    num_envs: int
    physics_dt: float

    def reset_to(self, env_ids: Tensor, state: ReferenceState) -> None:
        """Place robots ``env_ids`` (long, (M,)) at ``state`` (batch M)."""

    def step(self, joint_targets: Tensor, decimation: int) -> RobotState:
        """Hold ``joint_targets`` (N, 12) for ``decimation`` physics steps; return the new state."""

    def state(self) -> RobotState:
        """The current state without stepping."""

    def set_pd_gains(self, env_ids: Tensor, kp: Tensor, kd: Tensor) -> None:
        """Per-robot gains, (M,) or (M, 12)."""

    def set_friction(self, env_ids: Tensor, friction: Tensor) -> None:
        """Sliding friction coefficient (M,) between the feet and the ground."""

    def set_added_base_mass(self, env_ids: Tensor, added_mass: Tensor) -> None:
        """Mass (kg, (M,)) added to the trunk (negative removes)."""

    def push(self, env_ids: Tensor, delta_lin_vel_w: Tensor) -> None:
        """Add (M, 3) to the trunk's world linear velocity (an impulse push)."""

    def close(self) -> None:
        ...


@runtime_checkable
class ReferenceSampler(Protocol):
    """Draws reference states from motion data (reference state initialisation)."""

    def sample_states(self, n: int, generator=None) -> ReferenceState:
        ...
