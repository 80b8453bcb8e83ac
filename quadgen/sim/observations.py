"""Observation functions shared by every simulator and by the motion data.

Policy observation (48, the paper's o_t): joint positions relative to the
default pose (12), joint velocities (12), projected gravity (3), base angular
velocity in the trunk frame (3), command (6), previous action (12). The
critic adds the trunk-frame base linear velocity (3) as a privileged input.

AMP observation (43, Escontrela et al. 2022 "Adversarial Motion Priors Make
Good Substitutes for Complex Reward Functions"): joint positions (12), toe
positions in the trunk frame (12), base linear velocity (3) and angular
velocity (3) in the trunk frame, joint velocities (12), base height (1). The
same function is applied to simulator states and to motion clips, so the
discriminator compares like with like.
"""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.sim.state import RobotState

POLICY_OBS_DIM = 48
CRITIC_OBS_DIM = 51
AMP_OBS_DIM = 43
COMMAND_DIM = 6
NUM_ACTIONS = 12

#: Slices of the AMP observation, for tests and for reading it back.
AMP_SLICES = {
    "joint_pos": slice(0, 12),
    "foot_pos_b": slice(12, 24),
    "base_lin_vel_b": slice(24, 27),
    "base_ang_vel_b": slice(27, 30),
    "joint_vel": slice(30, 42),
    "base_height": slice(42, 43),
}


def policy_observation(state: RobotState, command: Tensor, last_action: Tensor, default_joint_pos: Tensor) -> Tensor:
    """(N, 48). ``command`` (N, 6): the commanded base linear velocity
    (vx, vy, 0) and angular velocity (0, 0, yaw rate) in the trunk's heading
    frame, as the paper's C in R^6; ``default_joint_pos`` (12,)."""
    return torch.cat(
        [
            state.joint_pos - default_joint_pos,
            state.joint_vel,
            state.projected_gravity,
            state.base_ang_vel_b,
            command,
            last_action,
        ],
        dim=-1,
    )


def critic_observation(policy_obs: Tensor, state: RobotState) -> Tensor:
    """(N, 51): the policy observation plus the privileged base linear velocity."""
    return torch.cat([policy_obs, state.base_lin_vel_b], dim=-1)


def amp_features(joint_pos: Tensor, foot_pos_b: Tensor, base_lin_vel_b: Tensor, base_ang_vel_b: Tensor,
                 joint_vel: Tensor, base_height: Tensor) -> Tensor:
    """(..., 43) from the named parts; ``foot_pos_b`` (..., 4, 3), ``base_height`` (...,)."""
    return torch.cat(
        [joint_pos, foot_pos_b.flatten(-2), base_lin_vel_b, base_ang_vel_b, joint_vel, base_height.unsqueeze(-1)],
        dim=-1,
    )


def amp_observation(state: RobotState) -> Tensor:
    """(N, 43) AMP observation of simulator states."""
    return amp_features(state.joint_pos, state.foot_pos_b, state.base_lin_vel_b, state.base_ang_vel_b,
                        state.joint_vel, state.base_height)


def clip_amp_observation(clip: MotionClip) -> Tensor:
    """(T, 43) float32 AMP observation of every frame of a motion clip."""
    return amp_features(clip.joint_pos, clip.foot_pos_base, clip.base_lin_vel, clip.base_ang_vel,
                        clip.joint_vel, clip.root_pos[:, 2]).float()
