"""Retarget the AI4Animation dog keypoint takes to a quadruped robot.

Method (every step batched over all frames, loops only over the 4 legs):

1. **Heading.** The whole take is turned about world z so that the dog's
   travel maps to +x (``heading='travel'``: the speed-weighted circular mean
   of the trunk heading goes to 0). In this data the straight takes travel
   towards -0.45 pi .. -0.49 pi in the z-up world, so the turn is about
   +0.47 pi, which is the constant the public A1 retargeting used for every
   take; ``heading`` also accepts 'initial', 'none' or a fixed angle.
   The take is then moved so the first root position is at x = y = 0.
2. **Scale.** All keypoints are scaled about the origin by ``s``:
   ``scale='body_length'`` (default) s = robot body length (distance between
   the front and rear thigh joints) / dog body length (hip centre to shoulder
   centre, 0.435 m median while upright), which puts the robot's hips where
   the dog's limbs start: 0.841 for the A1 (the public A1 clips used 0.825),
   1.103 for the AlienGo; ``'leg_length'`` uses thigh + calf over the dog's
   hind-leg bone chain (0.448 m); a number is used as is.
3. **Root.** Position: the trunk centre, midway between the hip centre
   (keypoints 16, 20) and the shoulder centre (6, 11) (``root_position=
   'limbs'``), or midway between pelvis 0 and neck 3 (``'spine'``, as the
   public retargeting). Orientation: forward = shoulder centre - hip centre
   (``forward='limbs'``) or neck - pelvis (``'spine'``); left = (left - right
   shoulder) + (left - right hip); up = forward x left; Gram-Schmidt. The
   forward and left vectors and the position are low-pass filtered before the
   orthonormalisation.
4. **Toe targets.** Each dog toe relative to the root of its limb (scapula
   6/11, hip 16/20), scaled, is placed at the robot's *leg root* (the thigh
   joint, directly above the toe of the zero pose) in the world, plus an
   optional sideways offset: the dog's leg vector becomes the robot's. With
   ``toe_height='dog'`` (default) the target keeps the scaled dog toe's own
   height, so feet touch the ground where the dog's did whatever the root
   choice; ``'leg'`` takes the height from the leg root too. Toe tracks are
   low-pass filtered.
5. **Ground.** The ground height is estimated from the per-frame lowest toe
   target: the ``ground_quantile`` quantile (0.25) of that series, robust to
   flight phases (gallop) and to single low outliers; everything is shifted so
   that this height becomes ``foot_radius`` (the toe sphere centre one radius
   above z = 0). Remaining targets below ``foot_radius`` are lifted to it.
6. **Contacts and pinning** (``pin_contacts``). A toe is in contact where its
   target is low (< ``contact_height`` above the ground) and slow
   (< ``contact_speed`` horizontally), in runs of at least
   ``min_contact_frames``. Over each contact run the horizontal target is
   replaced by its mean over the run (and, with ``pin_height``, the height by
   the ground height), with a raised-cosine blend over up to
   ``blend_frames`` swing frames on either side so the swing stays smooth.
7. **IK** per leg with :func:`quadgen.robots.ik.solve_leg_ik`: the closed
   form for every frame, the iterative refinement only for frames with a
   target out of reach. Where a toe still ends below the ground (a leg folded
   to its limit under a low trunk, a hip at its abduction limit) the root is
   raised by that depth (smoothed over +-0.1 s) and the IK solved again
   (``lift_root_to_clear_ground``, two passes).
8. **Smoothing** of the joint angles (zero-phase, ``joint_cutoff_hz``); with
   ``smooth_keeps_contacts`` a leg keeps its exact IK angles while its foot is
   in contact (blended over ``blend_frames``), so smoothing cannot make pinned
   feet slide. Then the angles are clamped to the limits again; the quality
   numbers are measured on the final clip by FK.

The output clip keeps the take's 60 fps; ``meta`` holds the take name, the
config, the scale, the heading turn and the ground shift.

Comparison with the public A1 clips (``amp_a1/``): :func:`compare_with_reference`
and :data:`PUBLIC_A1_SEGMENTS` (the take frames each public clip was cut
from, verified against the data: the public clips' foot heights correlate at
1.0000 with the dog's toe heights only at those frames). Measured over all 13
clips (``benchmarks/retarget.py --compare``): mean absolute joint-angle
difference 0.045 rad (0.031-0.069 per clip) with
:meth:`RetargetConfig.public_a1_like`, 0.119 rad (0.099-0.134) with the
default geometry, whose limb-based trunk is pitched ~0.1 rad nose-up against
the public clips' spine-based one and whose front legs are straighter (the
public IK did not reach the scaled dog toes: its toe heights are 0.76x, not
0.825x, the dog's).

Leg sides: keypoints 6-10 and 16-19 are the dog's *left* legs in the z-up,
right-handed world (see :mod:`quadgen.data.formats.dog_keypoints`); the public
A1 clips' FL/RL feet follow them.
"""

from __future__ import annotations

import os
from typing import Any, Callable

import torch
from torch import Tensor

from quadgen.data import filters
from quadgen.data.clip import MotionClip
from quadgen.data.formats.dog_keypoints import KeypointTake, iter_dog_takes, read_dog_keypoints
from quadgen.data.retargeting.comparison import (
    JOINT_LABELS,
    PUBLIC_A1_SEGMENTS,
    compare_with_reference,
    find_alignment,
)
from quadgen.data.retargeting.contacts import detect_contacts, pin_contacts
from quadgen.data.retargeting.dimensions import DOG_BODY_LENGTH, DOG_LEG_LENGTH, robot_dimensions, scale_factor
from quadgen.data.retargeting.joints import clamp_to_limits, keep_contact_angles
from quadgen.data.retargeting.leg_ik import lift_root_to_clear_ground, solve_ik
from quadgen.data.retargeting.quality import retarget_quality, upright_frames
from quadgen.data.retargeting.toes import ground_shift, raised, toe_targets
from quadgen.data.retargeting.trunk import heading_turn, orthonormal_frame, rot_z, trunk_axes
from quadgen.utils import rotations as rot
from quadgen.data.config import RetargetConfig

#: the default retargeting (frozen, so one instance serves every call)
DEFAULT_RETARGET = RetargetConfig()

__all__ = [
    "RetargetConfig",
    "retarget_take",
    "retarget_all",
    "compare_with_reference",
    "find_alignment",
    "robot_dimensions",
    "PUBLIC_A1_SEGMENTS",
    "DOG_BODY_LENGTH",
    "DOG_LEG_LENGTH",
    "JOINT_LABELS",
]

#: ``smooth(x (T, ...), cutoff_hz)``: the zero-phase low-pass filter of a retarget's tracks
Smoother = Callable[[Tensor, float], Tensor]


def track_smoother(config: RetargetConfig, fps: float) -> Smoother:
    """The filter of ``config`` (``filter``, ``filter_order``, Savitzky-Golay window) over the time
    axis of tracks at ``fps``; a cutoff above 0.45 ``fps`` is lowered to it."""

    def smooth(x: Tensor, cutoff_hz: float) -> Tensor:
        return filters.smooth(
            x, fps, method=config.filter, cutoff_hz=min(cutoff_hz, 0.45 * fps), order=config.filter_order,
            window=config.savgol_window, polyorder=config.savgol_polyorder, dim=0,
        )

    return smooth


def take_positions(take: KeypointTake) -> Tensor:
    """The take's keypoints as (T, 27, 3) float64, T >= 2; a ValueError naming the take otherwise."""
    p = torch.as_tensor(take.positions, dtype=torch.float64)
    if p.dim() != 3 or p.shape[1:] != (27, 3):
        raise ValueError(f"{take.source or take.name}: positions must be (T, 27, 3), got {tuple(p.shape)}")
    if p.shape[0] < 2:
        raise ValueError(f"{take.source or take.name}: a take needs at least 2 frames, got {p.shape[0]}")
    return p


def retargeted_clip(take: KeypointTake, robot: str, root_pos: Tensor, R: Tensor, joint_pos: Tensor,
                    config: RetargetConfig, scale: float, turn: float, origin: Tensor, shift: float) -> MotionClip:
    """The retargeted take at its own fps, ``meta`` holding the take name, the config, the scale,
    the heading turn, the origin and ground shifts (and the take's frame range when it has one)."""
    return MotionClip(
        name=take.name, robot=robot, fps=float(take.fps), root_pos=root_pos,
        root_quat=rot.make_continuous(rot.from_matrix(R), dim=0), joint_pos=joint_pos,
        source=take.source, licence=take.licence,
        meta={
            "take": take.name,
            "retarget": "quadgen.data.retarget",
            "retarget_config": config.to_dict(),
            "scale": scale,
            "heading_turn_rad": turn,
            "origin_shift_m": [float(origin[0]), float(origin[1])],
            "ground_shift_m": shift,
            **({"frame_range": list(take.meta["frame_range"])} if "frame_range" in take.meta else {}),
        },
    )


def retarget_take(
    take: KeypointTake,
    robot: str = "aliengo",
    config: RetargetConfig = DEFAULT_RETARGET,
) -> tuple[MotionClip, dict[str, Any]]:
    """Retarget one dog take to ``robot``; returns the clip and its quality numbers.

    The steps are those of the module docstring, each a function of :mod:`quadgen.data.retargeting`.
    The quality numbers are measured on the returned clip by FK
    (:func:`~quadgen.data.retargeting.quality.retarget_quality` lists them), plus
    ``root_lifted_frames``, ``scale``, ``heading_turn_rad``, ``ground_shift_m`` and ``pin_contacts``.
    """
    dims = robot_dimensions(robot)
    spec = dims["spec"]
    fps = float(take.fps)
    p = take_positions(take)
    smooth = track_smoother(config, fps)

    # 1-2. heading, origin, scale
    turn = heading_turn(p, fps, config.heading, config.root_position, config.forward)
    s = scale_factor(config.scale, dims, config.dog_body_length, config.dog_leg_length)
    p = (p @ rot_z(turn).T) * s

    # 3. root: the filtered trunk centre, forward and left vectors, then orthonormalised
    centre, fwd, left = (smooth(x, config.root_cutoff_hz) for x in trunk_axes(p, config.root_position, config.forward))
    R = orthonormal_frame(fwd, left)                        # (T, 3, 3) body -> world
    origin = torch.tensor([float(centre[0, 0]), float(centre[0, 1]), 0.0], dtype=torch.float64)
    centre = centre - origin
    p = p - origin

    # 4. toe targets: dog leg vectors placed at the robot's leg roots
    targets = toe_targets(p, centre, R, dims["leg_root"], config.toe_lateral_offset, config.toe_height)
    targets = smooth(targets, config.toe_cutoff_hz)

    # 5. ground
    radius = float(spec.foot_radius)
    shift = ground_shift(targets, radius, config.ground_quantile)
    targets, centre = raised(targets, shift), raised(centre, shift)
    dog_targets = targets.clone()

    # 6. contacts and pinning
    contact = detect_contacts(targets, fps, radius, config.contact_height, config.contact_speed,
                              config.min_contact_frames)
    if config.pin_contacts and bool(contact.any()):
        targets = pin_contacts(targets, contact, radius, config.pin_height, config.blend_frames)
    if config.clamp_ground:
        targets[..., 2] = targets[..., 2].clamp_min(radius)
    root_pos = raised(centre, config.root_height_offset)  # moves the trunk only; toes stay where they are

    # 7. IK in the body frame
    q, ik_residual = solve_ik(robot, R, root_pos, targets, config.ik_refine_iters)
    lifted_frames = 0
    if config.lift_root_to_clear_ground:
        root_pos, q, ik_residual, lifted_frames = lift_root_to_clear_ground(
            robot, R, root_pos, targets, q, ik_residual, fps, radius, config.ik_refine_iters)

    # 8. smooth joints, clamp
    if config.joint_cutoff_hz is not None:
        q_smooth = smooth(q, config.joint_cutoff_hz)
        keep = config.smooth_keeps_contacts and bool(contact.any())
        q = keep_contact_angles(q, q_smooth, contact, config.blend_frames) if keep else q_smooth
    q, excess = clamp_to_limits(q, spec.lower.to(torch.float64), spec.upper.to(torch.float64))

    clip = retargeted_clip(take, robot, root_pos, R, q, config, s, turn, origin, shift)
    upright = upright_frames(p, shift, s, config.upright_hip_fraction)
    quality = {
        **retarget_quality(clip, targets, dog_targets, contact, excess, ik_residual, upright),
        "root_lifted_frames": lifted_frames,
        "scale": s,
        "heading_turn_rad": turn,
        "ground_shift_m": shift,
        "pin_contacts": config.pin_contacts,
    }
    clip.meta["contact_fraction_per_foot"] = [float(c) for c in contact.double().mean(dim=0)]
    return clip, quality


def retarget_all(
    data_dir: str | os.PathLike[str],
    robot: str = "aliengo",
    config: RetargetConfig = DEFAULT_RETARGET,
) -> list[tuple[MotionClip, dict[str, Any]]]:
    """Retarget every take under ``data_dir`` (or its ``ai4animation_dog_keypoints``
    folder); returns (clip, quality) per take, sorted by file name."""
    paths = iter_dog_takes(data_dir)
    if not paths:
        raise FileNotFoundError(f"{data_dir}: no dog_*_joint_pos.txt takes found")
    return [retarget_take(read_dog_keypoints(p), robot, config) for p in paths]

