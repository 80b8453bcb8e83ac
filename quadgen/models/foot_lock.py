"""Foot locking: pin the toes a generated motion puts on the ground, by leg IK.

A kinematic generator trained on joint angles regresses to the mean pose of
its data: a stance toe comes out at the right height but carried along with
the trunk, so it slides (foot skating) or dips below the floor, and a contact
detector that asks for a still toe sees no step at all. Footskate cleanup in
the sense of Kovar, Schreiner and Gleicher, "Footskate Cleanup for Motion
Capture Editing" (SCA 2002): decide which toes are planted, give each planted
run one ground position, and move the legs (never the trunk) by inverse
kinematics to reach it, blending back to the generated toe path after lift-off.

Here, for generated frames ``(B, T, 21)`` that follow a start frame:

* a toe is *planted* where its sphere's lowest point is below
  ``height_threshold`` above the ground (z = 0);
* a stance begins where a toe lands and is anchored there, on the ground;
  the anchor is tethered: when the generated toe path drags more than
  ``max_offset`` (horizontal) away, the anchor follows it at that distance,
  so the toe slides only as far as the generated motion forces it to (and
  the legs stay within reach);
* after lift-off the horizontal offset a stance applied fades out linearly
  over ``release_frames`` frames (the toe rises on its generated path at once); a stance that lasts to the last frame moves its
  anchor evenly from where it landed to where the last frame (the caller's
  target, left exactly as it is) puts it (the same scan run backwards); no
  toe is left below the ground;
* the new toe positions go through :func:`quadgen.robots.ik.solve_leg_ik`
  (closed form + Levenberg-Marquardt, within the joint limits), seeded with
  the generated angles; legs whose toes did not move, or whose goal the IK
  misses by more than ``ik_tolerance``, keep their angles.

The anchors are a scan over the frames (each one depends on the one
before), batched over sequences and feet; the IK is one batched call. Only
inference uses it; the networks are trained on the raw motion.
"""

from __future__ import annotations


import torch
from torch import Tensor

from quadgen.models import state as st
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.robots.ik import solve_leg_ik
from quadgen.utils import rotations as rot
from quadgen.models.config import (  # noqa: F401 (moved to quadgen.models.config; importable from here too)
    FootLockConfig,
)


def _stance_offsets(toe: Tensor, planted: Tensor, radius: float, cfg: FootLockConfig) -> Tensor:
    """Offsets (B, T, 4, 3) that hold each stance at its tethered anchor, from frame 0 onwards.

    The anchor of a stance depends on the one before it (a taut tether drags it), so this is a
    scan over the frames; each step is batched over sequences and feet.
    """
    offsets = torch.zeros_like(toe)
    anchor = toe[:, 0, :, :2].clone()
    locked = planted[:, 0].clone()
    last_offset = torch.zeros_like(toe[:, 0])
    since = torch.full(planted[:, 0].shape, cfg.release_frames + 1.0, dtype=toe.dtype, device=toe.device)
    for t in range(1, toe.shape[1]):
        here = toe[:, t, :, :2]
        on = planted[:, t]
        anchor = torch.where((on & locked).unsqueeze(-1), anchor, here)  # a new stance starts where it lands
        slip = anchor - here
        dist = slip.norm(dim=-1, keepdim=True)
        # the tether: the toe slides only as far as the generated path drags it beyond max_offset
        anchor = torch.where(dist > cfg.max_offset, here + slip * (cfg.max_offset / dist.clamp_min(1e-12)), anchor)
        held = torch.cat([anchor - here, radius - toe[:, t, :, 2:]], -1)
        since = torch.where(on, torch.zeros_like(since), since + 1)
        fade = (1.0 - since / (cfg.release_frames + 1)).clamp(0, 1).unsqueeze(-1)
        # a lifted toe rises on its generated path at once (held low, a swing would read as a slide);
        # only its horizontal offset fades
        released = torch.cat([last_offset[..., :2] * fade, torch.zeros_like(last_offset[..., 2:])], -1)
        offsets[:, t] = torch.where(on.unsqueeze(-1), held, released)
        last_offset = torch.where(on.unsqueeze(-1), held, last_offset)
        locked = on
    return offsets


def lock_feet(states: Tensor, start: Tensor, robot: str, cfg: FootLockConfig | None = None) -> Tensor:
    """States (B, T, 21) with planted toes pinned to the ground; ``start`` (B, 21) is the frame before them.

    The trunk (root position and orientation) is unchanged; only the joint
    angles of legs whose toe target moved change. Returns the input's dtype.
    """
    cfg = cfg or FootLockConfig(enabled=True)
    if states.dim() != 3 or states.shape[-1] != st.STATE_DIM:
        raise ValueError(f"states must be (B, T, {st.STATE_DIM}), got {tuple(states.shape)}")
    if start.shape != (states.shape[0], st.STATE_DIM):
        raise ValueError(f"start must be ({states.shape[0]}, {st.STATE_DIM}), got {tuple(start.shape)}")
    spec, kin = get_robot(robot), get_kinematics(robot)
    seq = torch.cat([start.unsqueeze(1), states], 1).to(torch.float64)  # frame 0 is the given start
    pos, quat, joints = st.unpack_state(seq)
    toe = kin.forward(pos, quat, joints).foot_pos  # (B, T+1, 4, 3) toe sphere centres
    radius = float(spec.foot_radius)
    planted = (toe[..., 2] - radius) < cfg.height_threshold  # (B, T+1, 4)
    # the stance that lasts to the last frame is anchored at that frame (the caller's target), by
    # the same scan run backwards in time; every other stance where it begins
    forward = _stance_offsets(toe, planted, radius, cfg)
    backward = _stance_offsets(toe.flip(1), planted.flip(1), radius, cfg).flip(1)
    final_stance = planted.flip(1).to(torch.int8).cumprod(1).flip(1).bool()  # (B, T+1, 4)
    # across that stance the anchor moves evenly from where it landed to where it must end
    T1 = seq.shape[1]
    onset = (T1 - final_stance.sum(1, keepdim=True)).to(torch.float64)  # (B, 1, 4)
    t = torch.arange(T1, dtype=torch.float64, device=seq.device).view(1, -1, 1)
    blend = ((t - onset) / (T1 - 1 - onset).clamp_min(1.0)).clamp(0, 1).unsqueeze(-1)
    offsets = torch.where(final_stance.unsqueeze(-1), forward + blend * (backward - forward), forward)
    goal = toe + offsets
    goal = torch.cat([goal[..., :2], goal[..., 2:].clamp(min=radius)], -1)  # nothing below the floor
    goal[:, -1] = toe[:, -1]
    moved = (goal - toe).norm(dim=-1) > 1e-9  # (B, T+1, 4)
    goal_base = rot.rotate_inverse(quat.unsqueeze(-2).expand(toe.shape[:-1] + (4,)), goal - pos.unsqueeze(-2))
    solved, residual = solve_leg_ik(spec, goal_base, initial=joints)
    moved = moved & (residual <= cfg.ik_tolerance)
    per_joint = moved.repeat_interleave(3, dim=-1)  # canonical order: 3 joints per leg, legs in foot order
    new_joints = torch.where(per_joint, solved.to(joints.dtype), joints)[:, 1:]
    out = states.clone()
    out[..., st.JOINTS] = new_joints.to(states.dtype)
    return out
