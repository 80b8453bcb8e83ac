"""Ground-contact repair of clips whose stance feet slide and sink: stance toes locked on the ground by the leg IK.

The video-extracted AlienGo clips (``arclab_aliengo``: the robot zoo's note) have a trunk too low
and tilted, so a toe sits 3-9 cm under the ground, and stance toes that slide at 0.2-1.5 m/s.
The one real tripod is such a clip; to be expert data a robot can follow (issue 21) its ground
contact is repaired as a data-prep step (``data.dataset.contact_fix``), before gait labelling:

1. contacts by the clip's own source rule (:func:`quadgen.data.gait.clip_contacts`), cleaned by a
   running majority of ``smooth_s`` seconds;
2. the root is raised (never lowered) by the median depth of the stance toe spheres below
   z = 0, so that the typical stance foot rests on the ground rather than the legs folding to
   reach it;
3. each foot's contact run is locked to one place: the mean horizontal position of its toe over
   the run, the toe sphere resting on z = 0 (the classic foot-locking of motion retargeting:
   Kovar, Schreiner & Gleicher, "Footskate cleanup for motion capture editing", SCA 2002);
4. between runs the toe keeps its own horizontal motion plus a correction interpolated linearly
   in time from the previous run's lock offset to the next one's, so a swing leaves and reaches
   the locked places without a jump, and its height above z = 0 is its height above the ground
   the contact rule measured it from (:func:`quadgen.data.gait.contact_ground`: for these clips
   each foot's own level), so no toe sphere is below z = 0 and a swing stays a swing; a foot the rule never finds in contact
   (the paw a tripod holds up) is raised as a whole until its lowest point is ``held_clearance_m``
   above the ground (the limp's paw hangs 1-8 cm over a ground its sunk neighbours define; once they
   rest on z = 0 it would brush the ground);
5. all legs are re-solved with :func:`quadgen.robots.ik.solve_leg_ik` from the original angles
   (the same knee branch), inside the joint limits; the toe error left (``ik_residual_max_m``)
   is reported and must stay under ``max_residual_m``.

Batched over frames and feet; the trunk's horizontal motion and orientation are kept.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.config import ContactFixConfig
from quadgen.data.feasibility.measures import majority_frames
from quadgen.data.footfall import smooth_contacts
from quadgen.data.gait import clip_contacts, contact_ground
from quadgen.robots.ik import solve_leg_ik
from quadgen.robots.spec import get_robot
from quadgen.utils import rotations as rot
from quadgen.vocabulary import FOOT_NAMES

__all__ = ["ContactFixConfig", "fix_ground_contact", "run_means"]


def run_means(values: Tensor, mask: Tensor) -> Tensor:
    """(T, F, D): at each masked frame the mean of ``values`` (T, F, D) over its contiguous run of ``mask`` (T, F); 0 elsewhere."""
    T = mask.shape[0]
    starts = mask & torch.cat([torch.ones_like(mask[:1]), ~mask[:-1]], dim=0)
    run_id = torch.cumsum(starts.to(torch.long), dim=0) - 1  # (T, F), run index per foot at masked frames
    run_id = torch.where(mask, run_id, torch.full_like(run_id, T))  # unmasked frames to a spare bin
    F, D = values.shape[1], values.shape[2]
    sums = torch.zeros(T + 1, F, D, dtype=values.dtype).scatter_add_(0, run_id.unsqueeze(-1).expand(T, F, D), values)
    counts = torch.zeros(T + 1, F, dtype=values.dtype).scatter_add_(0, run_id, torch.ones_like(values[..., 0]))
    means = sums / counts.clamp_min(1).unsqueeze(-1)
    return torch.where(mask.unsqueeze(-1), means.gather(0, run_id.unsqueeze(-1).expand(T, F, D)), torch.zeros_like(values))


def _interpolate_between_runs(offset: Tensor, mask: Tensor) -> Tensor:
    """(T, F, D): ``offset`` at masked frames; elsewhere linear in time between the nearest masked frames before
    and after (constant beyond the first and last; 0 for a foot never masked)."""
    T = mask.shape[0]
    t = torch.arange(T).unsqueeze(-1).expand_as(mask)
    prev = torch.cummax(torch.where(mask, t, torch.full_like(t, -1)), dim=0).values
    nxt = torch.flip(torch.cummin(torch.flip(torch.where(mask, t, torch.full_like(t, T)), [0]), dim=0).values, [0])
    has_prev, has_next = prev >= 0, nxt < T
    p, n = prev.clamp(0, T - 1), nxt.clamp(0, T - 1)
    D = offset.shape[-1]
    op = offset.gather(0, p.unsqueeze(-1).expand(T, mask.shape[1], D))
    on = offset.gather(0, n.unsqueeze(-1).expand(T, mask.shape[1], D))
    w = ((t - prev).to(offset.dtype) / (nxt - prev).clamp_min(1).to(offset.dtype)).unsqueeze(-1)
    both = (1 - w) * op + w * on
    out = torch.where((has_prev & has_next).unsqueeze(-1), both,
                      torch.where(has_prev.unsqueeze(-1), op, torch.where(has_next.unsqueeze(-1), on, torch.zeros_like(op))))
    return torch.where(mask.unsqueeze(-1), offset, out)


def fix_ground_contact(clip: MotionClip, cfg: ContactFixConfig | None = None) -> tuple[MotionClip, dict[str, Any]]:
    """``clip`` with its stance toes locked on the ground (module docstring); returns (clip, report)."""
    cfg = cfg or ContactFixConfig()
    spec = get_robot(clip.robot)
    contact = smooth_contacts(clip_contacts(clip), majority_frames(cfg.smooth_s, clip.fps))  # 1.
    toes = clip.foot_pos_world  # (T, 4, 3) toe centres
    bottom = toes[..., 2] - spec.foot_radius
    depth = -bottom[contact] if bool(contact.any()) else bottom.new_zeros(1)
    lift = max(0.0, float(depth.median()))  # 2.
    root = clip.root_pos.clone()
    root[:, 2] += lift
    locked = run_means(toes[..., :2], contact)  # 3. (T, 4, 2)
    target = toes.clone()
    target[..., :2] = toes[..., :2] + _interpolate_between_runs(locked - toes[..., :2], contact)  # 4.
    above_own_ground = (bottom - contact_ground(clip)).clamp_min(0.0)  # the height the rule reads
    target[..., 2] = spec.foot_radius + torch.where(contact, torch.zeros_like(bottom), above_own_ground)
    held = ~contact.any(0)  # (4,)
    raise_held = (cfg.held_clearance_m - (target[..., 2] - spec.foot_radius).min(0).values).clamp_min(0.0) * held
    target[..., 2] = target[..., 2] + raise_held
    T = clip.num_frames
    toes_b = rot.rotate_inverse(clip.root_quat.unsqueeze(1).expand(T, 4, 4), target - root.unsqueeze(1))
    joint_pos, residual = solve_leg_ik(clip.robot, toes_b, initial=clip.joint_pos)  # 5.
    worst = float(residual.max())
    where = clip.source or clip.name
    if worst > cfg.max_residual_m:
        raise ValueError(f"{where}: data.dataset.contact_fix: the leg IK misses a locked toe by {worst:.4f} m "
                         f"(> max_residual_m {cfg.max_residual_m})")
    out = MotionClip(name=clip.name, robot=clip.robot, fps=clip.fps, root_pos=root, root_quat=clip.root_quat,
                     joint_pos=joint_pos, source=clip.source, licence=clip.licence, synthetic=clip.synthetic,
                     meta=dict(clip.meta))
    step = (toes[1:, :, :2] - toes[:-1, :, :2]).norm(dim=-1) * clip.fps
    stance_steps = contact[1:] & contact[:-1]
    report = {
        "type": "ground_contact_fix",
        "clip": clip.name,
        "root_lift_m": round(lift, 5),
        "held_feet_raised_m": {FOOT_NAMES[i]: round(float(raise_held[i]), 5) for i in range(4) if bool(held[i])},
        "stance_slip_mean_before_mps": float(step[stance_steps].mean()) if bool(stance_steps.any()) else 0.0,
        "penetration_max_before_m": float((-bottom).clamp_min(0).max()),
        "penetration_max_after_m": float((-out.foot_height).clamp_min(0).max()),
        "ik_residual_max_m": worst,
        "contact_frames": int(contact.sum()),
        "config": cfg.to_dict(),
    }
    out.meta["contact_fix"] = report
    return out, report
