"""Synthetic tripod augmentation: hold one front leg up, re-solve the other three.

Real tripod data is one 1.6 s AlienGo clip, so the dataset builder can make
more from trot and walk segments (switch: ``TripodAugmentConfig.enabled``).
For a source segment of T frames, all batched over the frames:

1. Blend weight ``b(t)``: a smoothstep from 0 to 1 over the first
   ``blend_s`` seconds and back to 0 over the last ``blend_s`` seconds
   (``blend_out=False`` keeps it up to the end); 1 in between.
2. Trunk shift: the centroid of the three support toes (the feet other than
   ``lifted_foot``) is expressed in the heading frame of the trunk (yaw only)
   relative to the trunk origin and averaged over the segment; the trunk moves
   horizontally by ``b(t) * shift_fraction`` of that offset (rotated back by
   each frame's heading), i.e. laterally and rearward over the support
   triangle. Height and orientation are kept.
3. Held leg: the lifted toe's trunk-frame (x, y) is its mean over the segment,
   moved ``tuck_back`` metres rearward; its trunk-frame z is solved per frame so
   that the toe sphere's lowest point is ``lift_height`` above the ground (the
   clip's ground estimate: the ``ground_quantile`` quantile of the per-frame
   lowest toe). The target is blended from the original toe by ``b(t)``.
4. Support legs: their original *world* toe positions are expressed in the
   shifted trunk frame, and all four legs are re-solved with
   :func:`quadgen.robots.ik.solve_leg_ik` (initialised at the original angles,
   so the same knee branch is kept); the IK clamps every angle to the joint
   limits. The toe error of the support legs (by full forward kinematics) is
   the residual reported in ``meta['augmentation']``.

Every output frame is marked synthetic. Caveat: this is kinematic. In a trot
source, the phase in which the lifted foot's diagonal partner is the only
other foot down leaves the body on one foot; walk sources (three or four feet
down) give physically more plausible tripods.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.robots.spec import get_robot
from quadgen.robots.ik import solve_leg_ik
from quadgen.utils import rotations as rot
from quadgen.vocabulary import FOOT_NAMES
from quadgen.data.config import (  # noqa: F401 (moved to quadgen.data.config; importable from here too)
    TripodAugmentConfig,
)


def blend_weights(num_frames: int, blend_frames: int, blend_out: bool = True) -> Tensor:
    """(T,) smoothstep ramp 0 -> 1 over ``blend_frames`` (and back at the end when ``blend_out``)."""
    t = torch.arange(num_frames, dtype=torch.float64)
    if blend_frames <= 0:
        return torch.ones(num_frames, dtype=torch.float64)

    def smoothstep(x: Tensor) -> Tensor:
        x = x.clamp(0.0, 1.0)
        return x * x * (3.0 - 2.0 * x)

    w = smoothstep(t / blend_frames)
    if blend_out:
        w = w * smoothstep((num_frames - 1 - t) / blend_frames)
    return w


def support_shift(clip: MotionClip, support: list[int], weight: Tensor, shift_fraction: float) -> tuple[Tensor, Tensor]:
    """Step 2: the trunk's horizontal move towards the support-triangle centroid.

    The centroid of the ``support`` toes relative to the trunk origin, in the heading frame and
    averaged over the clip (``offset_h``, (3,), z = 0), moved by ``weight * shift_fraction`` (T,)
    of it and rotated back by each frame's heading. Returns the world shift (T, 3) and ``offset_h``.
    """
    T = clip.num_frames
    q_yaw = rot.yaw_quaternion(rot.yaw_of(clip.root_quat))  # (T, 4)
    centroid_w = clip.foot_pos_world[:, support].mean(dim=1)  # (T, 3)
    offset_h = rot.rotate_inverse(q_yaw, centroid_w - clip.root_pos)  # heading frame
    offset_h = offset_h.mean(dim=0)
    offset_h = torch.stack([offset_h[0], offset_h[1], torch.zeros((), dtype=torch.float64)])
    shift_w = rot.rotate(q_yaw, offset_h.expand(T, 3)) * (shift_fraction * weight).unsqueeze(-1)  # (T, 3)
    return shift_w, offset_h


def held_toe_target(clip: MotionClip, lifted: int, root: Tensor, ground: Tensor, cfg: TripodAugmentConfig) -> Tensor:
    """Step 3: the held toe's trunk-frame target (T, 3) under the trunk at ``root`` (T, 3).

    Its (x, y) is the lifted toe's mean over the clip, ``tuck_back`` rearward; its z puts the toe
    centre ``foot_radius + lift_height`` above ``ground`` in the world, frame by frame.
    """
    spec = get_robot(clip.robot)
    target_z = ground + spec.foot_radius + cfg.lift_height  # toe-centre height in the world
    xy = clip.foot_pos_base[:, lifted, :2].mean(dim=0) + torch.tensor([-cfg.tuck_back, 0.0], dtype=torch.float64)
    R = rot.to_matrix(clip.root_quat)  # (T, 3, 3) body -> world
    r20, r21, r22 = R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]
    z_b = (target_z - root[:, 2] - r20 * xy[0] - r21 * xy[1]) / r22.clamp_min(1e-3)
    return torch.stack([xy[0].expand(clip.num_frames), xy[1].expand(clip.num_frames), z_b], dim=-1)


def leg_targets(clip: MotionClip, lifted: int, root: Tensor, held: Tensor, weight: Tensor) -> Tensor:
    """Step 4: trunk-frame toe targets (T, 4, 3) under the shifted trunk at ``root``: the support
    toes stay where they were in the world, the lifted one blends by ``weight`` into ``held``."""
    T = clip.num_frames
    toes_b = clip.foot_pos_base
    targets = rot.rotate_inverse(clip.root_quat.unsqueeze(1).expand(T, 4, 4), clip.foot_pos_world - root.unsqueeze(1))
    lifted_target = (1.0 - weight).unsqueeze(-1) * toes_b[:, lifted] + weight.unsqueeze(-1) * held
    return torch.cat([targets[:, :lifted], lifted_target.unsqueeze(1), targets[:, lifted + 1:]], dim=1)


def tripod_report(clip: MotionClip, out: MotionClip, lifted: int, support: list[int], weight: Tensor,
                  blend_frames: int, offset_h: Tensor, ground: Tensor, ik_residual: Tensor,
                  cfg: TripodAugmentConfig) -> dict[str, Any]:
    """What the augmentation did to ``clip``, measured on its result ``out`` by full FK: the support
    toes' residual against their original world positions, the held toe's lift, joints at a limit."""
    spec = get_robot(clip.robot)
    support_err = (out.foot_pos_world[:, support] - clip.foot_pos_world[:, support]).norm(dim=-1)  # (T, 3)
    held = weight >= 1.0 - 1e-9
    lift = out.foot_height[:, lifted] - ground
    lower = spec.lower.to(torch.float64)
    upper = spec.upper.to(torch.float64)
    return {
        "type": "synthetic_tripod",
        "source_clip": clip.name,
        "lifted_foot": cfg.lifted_foot,
        "lift_height_m": cfg.lift_height,
        "tuck_back_m": cfg.tuck_back,
        "blend_frames": blend_frames,
        "blend_out": cfg.blend_out,
        "shift_fraction": cfg.shift_fraction,
        "trunk_shift_heading_m": [round(float(cfg.shift_fraction * offset_h[0]), 5),
                                  round(float(cfg.shift_fraction * offset_h[1]), 5)],
        "ground_m": float(ground),
        "support_residual_max_m": float(support_err.max()),
        "support_residual_mean_m": float(support_err.mean()),
        "support_residual_max_by_foot_m": {FOOT_NAMES[f]: float(support_err[:, k].max()) for k, f in enumerate(support)},
        "lifted_residual_max_m": float(ik_residual[:, lifted].max()),
        "held_frames": int(held.sum()),
        "held_lift_mean_m": float(lift[held].mean()) if held.any() else None,
        "held_lift_min_m": float(lift[held].min()) if held.any() else None,
        "joints_at_limit": int(((out.joint_pos <= lower + 1e-9) | (out.joint_pos >= upper - 1e-9)).sum()),
        "config": cfg.to_dict(),
    }


def augment_tripod(clip: MotionClip, cfg: TripodAugmentConfig | None = None) -> tuple[MotionClip, dict[str, Any]]:
    """A synthetic tripod version of ``clip``; returns (clip, report). See the module docstring."""
    cfg = cfg or TripodAugmentConfig()
    if cfg.lifted_foot not in FOOT_NAMES:
        raise ValueError(f"lifted_foot must be one of {FOOT_NAMES}, got {cfg.lifted_foot!r}")
    lifted = FOOT_NAMES.index(cfg.lifted_foot)
    support = [i for i in range(4) if i != lifted]
    T = clip.num_frames
    blend_frames = int(round(cfg.blend_s * clip.fps))
    needed = (2 if cfg.blend_out else 1) * blend_frames + 1
    if T < needed:
        where = clip.source or clip.name
        raise ValueError(f"{where}: {T} frames are too few to blend a tripod in and out over {blend_frames} frames")
    b = blend_weights(T, blend_frames, cfg.blend_out)  # 1. (T,)

    shift_w, offset_h = support_shift(clip, support, b, cfg.shift_fraction)  # 2.
    root_new = clip.root_pos + shift_w
    ground = torch.quantile(clip.foot_height.min(dim=1).values, cfg.ground_quantile)
    held_b = held_toe_target(clip, lifted, root_new, ground, cfg)  # 3.
    targets = leg_targets(clip, lifted, root_new, held_b, b)  # 4.
    joint_pos, ik_residual = solve_leg_ik(clip.robot, targets, initial=clip.joint_pos)

    out = MotionClip(
        name=f"{clip.name}+tripod_{cfg.lifted_foot}",
        robot=clip.robot,
        fps=clip.fps,
        root_pos=root_new,
        root_quat=clip.root_quat,
        joint_pos=joint_pos,
        source=clip.source,
        licence=clip.licence,
        synthetic=torch.ones(T, dtype=torch.bool),
        meta=dict(clip.meta),
    )
    report = tripod_report(clip, out, lifted, support, b, blend_frames, offset_h, ground, ik_residual, cfg)
    out.meta["augmentation"] = report
    out.meta["augmented_from"] = clip.name
    return out, report
