"""The quality numbers of a retargeted clip, measured on the final clip by FK."""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.retargeting.dimensions import DOG_HIP_HEIGHT
from quadgen.robots.spec import get_kinematics, get_robot


def upright_frames(p: Tensor, height_shift: float, scale: float, hip_fraction: float) -> Tensor:
    """(T,) bool: frames where the dog's hip keypoints (16, 20) of the scaled keypoints ``p`` (T, 27, 3),
    raised by ``height_shift``, are above ``hip_fraction`` of their scaled walking height (lying and
    sitting frames are not upright)."""
    hip_height = 0.5 * (p[:, 16, 2] + p[:, 20, 2]) + height_shift
    return hip_height > hip_fraction * scale * DOG_HIP_HEIGHT


def joint_acc_rms(q: Tensor, fps: float) -> float:
    """Root mean square of the joint accelerations (rad/s^2) of (T, 12) angles by second differences."""
    if q.shape[0] < 3:
        return 0.0
    acc = (q[2:] - 2 * q[1:-1] + q[:-2]) * (fps * fps)
    return float(acc.pow(2).mean().sqrt())


def slip(toes: Tensor, contact: Tensor, fps: float) -> tuple[float, float]:
    """Horizontal toe travel while in contact: (mean speed m/s, total distance m).

    Only steps between two consecutive contact frames of the same foot count,
    so the lift-off and touch-down motion of a swing is never included."""
    if toes.shape[0] < 2:
        return 0.0, 0.0
    both = contact[1:] & contact[:-1]
    step = (toes[1:, :, :2] - toes[:-1, :, :2]).norm(dim=-1)
    n = int(both.sum())
    dist = float((step * both).sum())
    return (dist * fps / n if n else 0.0), dist


def retarget_quality(clip: MotionClip, targets: Tensor, dog_targets: Tensor, contact: Tensor, joint_excess: Tensor,
                     ik_residual: Tensor, upright: Tensor) -> dict[str, Any]:
    """Tracking, limit, slip and penetration numbers of the retargeted ``clip``.

    ``toe_error_mean_m``/``toe_error_max_m``/``toe_error_p95_m`` (toe vs its
    final target, after pinning), ``toe_error_over_1cm_fraction`` (of all
    toe-frames), ``toe_error_mean_upright_m`` (over the upright frames),
    ``toe_error_vs_dog_mean_m`` (toe vs the scaled dog toe before pinning/ground
    clamp), ``ik_residual_mean_m``, ``joint_acc_rms_rad_s2``, ``joint_limit_violations``
    (joint-frames beyond the limits before the final clamp) with
    ``joint_limit_excess_max_rad`` (the largest excess), and after it
    ``joint_limit_violations_after_clamp`` (0 unless the clamp is broken) and
    ``joint_at_limit_fraction`` (joint-frames resting on a limit),
    ``slip_speed_mps`` (mean horizontal toe speed over the contact frames
    detected on the dog's toes) and ``slip_distance_m`` (horizontal travel of
    all feet during those contacts), ``slip_speed_clip_contacts_mps`` (the
    same over :meth:`MotionClip.foot_contact` of the output clip),
    ``penetration_max_m`` (deepest toe sphere bottom below z = 0) and
    ``penetration_frames_fraction`` (frames with any toe > 1 mm below),
    ``contact_fraction``, ``upright_fraction``, ``frames``, ``seconds``,
    ``mean_speed_mps``, after ``take`` and ``robot``.

    ``targets`` (T, 4, 3) the final toe targets, ``dog_targets`` the scaled dog toes before pinning
    and the ground clamp, ``contact`` (T, 4) the contacts detected on them, ``joint_excess``
    (T, 12) the joint-frames' excess beyond the limits before the clamp, ``ik_residual`` (T, 4),
    ``upright`` (T,) bool (:func:`upright_frames`).
    """
    spec = get_robot(clip.robot)
    radius = float(spec.foot_radius)
    lower, upper = spec.lower.to(torch.float64), spec.upper.to(torch.float64)
    T, fps = clip.num_frames, clip.fps
    toes = get_kinematics(clip.robot).forward(clip.root_pos, clip.root_quat, clip.joint_pos).foot_pos
    err = (toes - targets).norm(dim=-1)
    err_dog = (toes - dog_targets).norm(dim=-1)
    viol_after = int(((clip.joint_pos < lower - 1e-9) | (clip.joint_pos > upper + 1e-9)).sum())
    at_limit = ((clip.joint_pos - lower).abs() < 1e-9) | ((clip.joint_pos - upper).abs() < 1e-9)
    slip_speed, slip_dist = slip(toes, contact, fps)
    depth = (radius - toes[..., 2]).clamp_min(0.0)
    v = clip.root_lin_vel_world[:, :2].norm(dim=-1)
    return {
        "take": clip.name,
        "robot": clip.robot,
        "frames": T,
        "seconds": round((T - 1) / fps, 4),
        "mean_speed_mps": float(v.mean()),
        "toe_error_mean_m": float(err.mean()),
        "toe_error_p95_m": float(torch.quantile(err.reshape(-1), 0.95)),
        "toe_error_max_m": float(err.max()),
        "toe_error_over_1cm_fraction": float((err > 0.01).double().mean()),
        "toe_error_mean_upright_m": float(err[upright].mean()) if bool(upright.any()) else float("nan"),
        "toe_error_vs_dog_mean_m": float(err_dog.mean()),
        "ik_residual_mean_m": float(ik_residual.mean()),
        "joint_acc_rms_rad_s2": float(joint_acc_rms(clip.joint_pos, fps)),
        "joint_limit_violations": int((joint_excess > 1e-9).sum()),
        "joint_limit_excess_max_rad": float(joint_excess.max()),
        "joint_limit_violations_after_clamp": viol_after,
        "joint_at_limit_fraction": float(at_limit.double().mean()),
        "slip_speed_mps": slip_speed,
        "slip_distance_m": slip_dist,
        "slip_speed_clip_contacts_mps": slip(toes, clip.foot_contact(), fps)[0],
        "penetration_max_m": float(depth.max()),
        "penetration_frames_fraction": float((depth > 1e-3).any(dim=1).double().mean()),
        "contact_fraction": float(contact.double().mean()),
        "upright_fraction": float(upright.double().mean()),
    }
