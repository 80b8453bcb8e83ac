"""RSMT's PAE input: 3D keypoint velocities (Song et al. 2023, after DeepPhase).

The keypoints of a quadruped are the origins of every URDF link in the root (body) frame; their
velocities, by central differences in time, replace the joint angular velocities our PAE reads.
"""

from __future__ import annotations

from types import SimpleNamespace

import torch
from torch import Tensor

from quadgen.models import state as st
from quadgen.training.sequences import SegmentFrames

#: the name of this input in spec.json, phases.pt and rsmt.json
PAE_INPUT = "keypoint_velocity_root_frame"


def root_frame_keypoints(joint_pos: Tensor, kinematics) -> Tensor:
    """Positions (..., L, 3) of every URDF link in the root (body) frame for joint angles (..., 12)."""
    lead = joint_pos.shape[:-1]
    zeros = torch.zeros(lead + (3,), dtype=joint_pos.dtype, device=joint_pos.device)
    ident = torch.zeros(lead + (4,), dtype=joint_pos.dtype, device=joint_pos.device)
    ident[..., 0] = 1.0
    return kinematics.forward(zeros, ident, joint_pos).link_pos


def keypoint_velocity(states: Tensor, kinematics, dt: float) -> Tensor:
    """RSMT's PAE input: velocities (..., T, 3L) of the root-frame link positions of states (..., T, 21).

    Laid out link-major ``[x0, y0, z0, x1, ...]`` in ``kinematics.link_names``
    order; central differences inside the sequence, one-sided at its ends
    (:func:`quadgen.models.state.joint_velocity`, which works on any channels).
    """
    pos = root_frame_keypoints(states[..., st.JOINTS], kinematics)
    return st.joint_velocity(pos.flatten(-2), dt)


def frames_keypoint_velocity(frames: SegmentFrames, kinematics) -> Tensor:
    """Keypoint velocities (N, 3L) of every frame of :class:`SegmentFrames`, segment by segment."""
    dt = 1.0 / frames.fps
    parts = [keypoint_velocity(frames.states[off:off + T], kinematics, dt).float()
             for off, T in zip(frames.offsets.tolist(), frames.segment_lengths)]
    return torch.cat(parts)


def keypoint_velocity_source(frames: SegmentFrames, velocities: Tensor) -> SimpleNamespace:
    """What :class:`PAEWindows` reads from frames, with the keypoint velocities as the PAE input."""
    return SimpleNamespace(offsets=frames.offsets, segment_lengths=frames.segment_lengths,
                           segment_gaits=frames.segment_gaits, joint_vel=velocities, split=frames.split,
                           gaits=frames.gaits)


def mean_link_length(kinematics) -> float:
    """Mean distance (m) between each link origin and its parent's at zero joint angles (zero offsets skipped)."""
    q0 = torch.zeros(len(kinematics.joint_names), dtype=torch.float64)
    pos = root_frame_keypoints(q0, kinematics)
    d = [float((pos[i] - pos[p]).norm()) for i, p in enumerate(kinematics.link_parents) if p >= 0]
    d = [x for x in d if x > 1e-6]
    return sum(d) / len(d)
