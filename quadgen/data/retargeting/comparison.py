"""Comparison of a retargeted take with the public A1 clips (``amp_a1/``) cut from the same frames.

:data:`PUBLIC_A1_SEGMENTS` holds the take frames each public clip was cut from, verified
against the data (the public clips' foot heights correlate at 1.0000 with the dog's toe heights
only at those frames); :func:`compare_with_reference` measures the differences, and
:func:`find_alignment` finds the offset where a clip fits a take's retarget best.
"""

from __future__ import annotations

from typing import Any, Sequence

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.utils import rotations as rot
from quadgen.vocabulary import LEG_NAMES, PART_NAMES

JOINT_LABELS = tuple(f"{leg}_{part}" for leg in LEG_NAMES for part in PART_NAMES)

# Public A1 clip -> (take, start, stop) of the 60 fps take frames it was cut
# from (stop exclusive; the clip has stop - start frames). Found by matching
# the clips' foot heights to the dog's toe heights over every offset of every
# take (correlation 1.0000 at these offsets, < 0.99 anywhere else). The
# README's list agrees for trot0, pace0, right_turn0 and left_turn0; its
# "trot2 run04 630-663" is only the last 33 of trot2's 183 frames, and the
# canter clips come from run00, not from run02 59-88.
PUBLIC_A1_SEGMENTS: dict[str, tuple[str, int, int]] = {
    "trot0": ("walk03", 448, 481),
    "trot1": ("walk03", 400, 547),
    "trot2": ("run04", 480, 663),
    "pace0": ("walk00", 162, 201),
    "pace1": ("walk00", 201, 400),
    "pace2": ("walk00", 400, 592),
    "canter0": ("run00", 430, 480),
    "canter1": ("run00", 380, 430),
    "canter2": ("run00", 480, 566),
    "right_turn0": ("walk09", 1085, 1124),
    "right_turn1": ("walk09", 560, 670),
    "left_turn0": ("walk09", 2404, 2450),
    "left_turn1": ("walk09", 120, 220),
}



def euler_zyx(q: Tensor) -> Tensor:
    """(yaw, pitch, roll) of R = Rz(yaw) Ry(pitch) Rx(roll), (..., 3)."""
    m = rot.to_matrix(q)
    yaw = torch.atan2(m[..., 1, 0], m[..., 0, 0])
    pitch = torch.asin((-m[..., 2, 0]).clamp(-1.0, 1.0))
    roll = torch.atan2(m[..., 2, 1], m[..., 2, 2])
    return torch.stack([yaw, pitch, roll], dim=-1)


def find_alignment(our_clip: MotionClip, reference: MotionClip) -> tuple[int, float]:
    """Offset into ``our_clip`` where ``reference`` fits best (lowest mean
    absolute joint-angle difference), and that difference; all offsets at once."""
    L = reference.num_frames
    if our_clip.num_frames < L:
        raise ValueError(f"{our_clip.name}: {our_clip.num_frames} frames, shorter than reference {reference.name} ({L})")
    windows = our_clip.joint_pos.unfold(0, L, 1)              # (N, 12, L)
    diff = (windows - reference.joint_pos.T.unsqueeze(0)).abs().mean(dim=(1, 2))
    k = int(diff.argmin())
    return k, float(diff[k])


def compare_with_reference(
    our_clip_a1: MotionClip,
    reference_clip: MotionClip,
    take_frame_range: Sequence[int] | None = None,
) -> dict[str, Any]:
    """Compare a retarget of a take with a public clip cut from the same frames.

    ``our_clip_a1`` is either the retarget of the whole take (then
    ``take_frame_range`` = (start, stop) cuts it) or already cut. Frames are
    paired one to one: the public clips' FrameDuration 0.01677 s is the
    take's 1/60 s rounded up (0.6 %), they were not resampled. Reports the
    mean absolute joint-angle difference per joint and overall (rad), the same
    after removing each joint's mean offset (shape only), root height
    difference, and orientation differences after removing the constant yaw
    offset between the two (the public clips keep their own heading).
    """
    ours = our_clip_a1
    if take_frame_range is not None:
        start, stop = int(take_frame_range[0]), int(take_frame_range[1])
        if ours.num_frames >= stop:
            ours = ours.slice(start, stop)
        elif ours.num_frames != stop - start:
            raise ValueError(
                f"{ours.name}: {ours.num_frames} frames, neither the whole take (>= {stop}) nor the cut {start}-{stop}"
            )
    n = min(ours.num_frames, reference_clip.num_frames)
    qa, qb = ours.joint_pos[:n], reference_clip.joint_pos[:n]
    d = qa - qb
    per_joint = d.abs().mean(dim=0)
    centred = (d - d.mean(dim=0, keepdim=True)).abs().mean(dim=0)
    # orientation: remove the constant yaw offset
    ea, eb = euler_zyx(ours.root_quat[:n]), euler_zyx(reference_clip.root_quat[:n])
    dyaw = rot.wrap_angle(eb[:, 0] - ea[:, 0])
    yaw_off = float(torch.atan2(torch.sin(dyaw).mean(), torch.cos(dyaw).mean()))
    turn = rot.yaw_quaternion(torch.full((n,), yaw_off, dtype=torch.float64))
    qa_rot = rot.multiply(turn, ours.root_quat[:n])
    rel = rot.multiply(rot.conjugate(reference_clip.root_quat[:n]), qa_rot)
    angle = rot.to_rotvec(rel).norm(dim=-1)
    e2 = euler_zyx(qa_rot)
    dh = ours.root_pos[:n, 2] - reference_clip.root_pos[:n, 2]
    va = ours.root_lin_vel_world[:n, :2].norm(dim=-1)
    vb = reference_clip.root_lin_vel_world[:n, :2].norm(dim=-1)
    ca, cb = qa - qa.mean(dim=0), qb - qb.mean(dim=0)
    den = ca.norm(dim=0) * cb.norm(dim=0)
    corr = torch.where(den > 0, (ca * cb).sum(dim=0) / den.clamp_min(1e-300), torch.nan).tolist()
    return {
        "reference": reference_clip.name,
        "take_frame_range": list(take_frame_range) if take_frame_range is not None else None,
        "frames_ours": ours.num_frames,
        "frames_reference": reference_clip.num_frames,
        "frames_compared": n,
        "fps_ours": ours.fps,
        "fps_reference": reference_clip.fps,
        "joint_mae_rad": float(per_joint.mean()),
        "joint_mae_per_joint_rad": {JOINT_LABELS[j]: float(per_joint[j]) for j in range(12)},
        "joint_mean_offset_rad": {JOINT_LABELS[j]: float(d[:, j].mean()) for j in range(12)},
        "joint_mae_offset_removed_rad": float(centred.mean()),
        "joint_correlation": {JOINT_LABELS[j]: corr[j] for j in range(12)},
        "joint_correlation_mean": float(torch.tensor(corr).nanmean()),
        "root_height_mae_m": float(dh.abs().mean()),
        "root_height_bias_m": float(dh.mean()),
        "yaw_offset_rad": yaw_off,
        "orientation_error_mean_rad": float(angle.mean()),
        "orientation_error_max_rad": float(angle.max()),
        "pitch_mae_rad": float((e2[:, 1] - eb[:, 1]).abs().mean()),
        "roll_mae_rad": float(rot.wrap_angle(e2[:, 2] - eb[:, 2]).abs().mean()),
        "yaw_mae_rad": float(rot.wrap_angle(e2[:, 0] - eb[:, 0]).abs().mean()),
        "speed_ratio": float(va.mean() / vb.mean().clamp_min(1e-9)),
    }
