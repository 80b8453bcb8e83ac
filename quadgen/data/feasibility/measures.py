"""Per-frame feasibility measurements of one clip, batched over its frames.

What each measures (``T`` frames, feet FR, FL, RR, RL):

* ``contact`` (T, 4) bool: the gait labeller's contacts (:func:`quadgen.data.gait.clip_contacts`,
  the rule of the clip's source and robot) after a running majority of ``smooth_s`` seconds, the
  labeller's own cleaning; ``feet_down`` (T,) how many;
* ``com`` / ``trunk`` (T, 2): the whole-body centre of mass (:mod:`.com`, URDF inertials) and the
  trunk origin projected on the ground; ``com_margin`` / ``trunk_margin`` (T,) their signed
  distance to the support polygon of the feet down (:mod:`.support`; NaN with no foot down);
* ``forward_speed`` (T,) m/s in the heading frame (:func:`quadgen.data.statistics.forward_speed`,
  the speed the AMP commands are derived from); ``yaw_rate`` (T-1,) rad/s of each expert pair of
  consecutive frames, the wrapped heading change over one frame;
* ``skating`` (T-1, 4) m/s horizontal toe speed over each step, and ``skating_mask`` where the foot
  is in contact (the labeller's contacts, before smoothing) at both ends of the step. The
  in-between benchmark's ``foot_skating`` (:mod:`quadgen.metrics.inbetween`) reads contact by
  height alone; on these clips that counts the low start and end of every swing (0.1-0.6 m/s on
  the real mocap, against 0.01-0.12 m/s of stance slip with the labeller's contacts). A foot
  sliding faster than the rule's speed threshold (AlienGo: 0.8 m/s) is not in contact at all, so
  it shows in the feet-down and support figures instead;
* ``penetration`` (T, 4) m depth of each toe sphere below the ground plane z = 0 (0 above it);
* ``joint_excess`` (T, 12) rad by which each joint passes its limit (0 inside), on the clip's
  joint angles as they are: nothing is clamped before this.

The measurements live in ``quadgen.data`` because the gate judges data before anything trains on
it; the metrics package sits above ``data``, so penetration (the benchmark's definition) and
skating are computed here rather than imported.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.feasibility.com import center_of_mass
from quadgen.data.feasibility.support import support_margin
from quadgen.data.footfall import smooth_contacts
from quadgen.data.gait import clip_contacts
from quadgen.data.statistics import forward_speed
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.utils import rotations as rot


class FrameMeasures(NamedTuple):
    contact: Tensor  # (T, 4) bool
    feet_down: Tensor  # (T,) long
    com: Tensor  # (T, 2)
    trunk: Tensor  # (T, 2)
    com_margin: Tensor  # (T,)
    trunk_margin: Tensor  # (T,)
    forward_speed: Tensor  # (T,)
    yaw_rate: Tensor  # (T-1,)
    skating: Tensor  # (T-1, 4)
    skating_mask: Tensor  # (T-1, 4) bool
    penetration: Tensor  # (T, 4)
    joint_excess: Tensor  # (T, 12)


def majority_frames(smooth_s: float, fps: float) -> int:
    """The odd number of frames of a ``smooth_s``-second running majority (1: none)."""
    n = int(round(smooth_s * fps))
    return 1 if n <= 1 else n + (n % 2 == 0)


def yaw_rates(clip: MotionClip) -> Tensor:
    """(T-1,) rad/s: the heading change of each pair of consecutive frames, wrapped to (-pi, pi], over one frame."""
    yaw = rot.yaw_of(clip.root_quat)
    return rot.wrap_angle(yaw[1:] - yaw[:-1]) * clip.fps


def measure_clip(clip: MotionClip, smooth_s: float = 0.05, joint_limit_tolerance: float = 1e-6) -> FrameMeasures:
    """Every per-frame measurement of the module docstring for ``clip``."""
    spec, kinematics = get_robot(clip.robot), get_kinematics(clip.robot)
    raw = clip_contacts(clip)
    contact = smooth_contacts(raw, majority_frames(smooth_s, clip.fps))
    feet = clip.foot_pos_world[..., :2]
    com = center_of_mass(kinematics, clip.root_pos, clip.root_quat, clip.joint_pos)[:, :2]
    trunk = clip.root_pos[:, :2]
    step = (clip.foot_pos_world[1:, :, :2] - clip.foot_pos_world[:-1, :, :2]).norm(dim=-1) * clip.fps
    lower, upper = spec.lower.to(clip.joint_pos.dtype), spec.upper.to(clip.joint_pos.dtype)
    excess = torch.relu(torch.maximum(lower - clip.joint_pos, clip.joint_pos - upper) - joint_limit_tolerance)
    return FrameMeasures(
        contact=contact,
        feet_down=contact.sum(-1),
        com=com,
        trunk=trunk,
        com_margin=support_margin(com, feet, contact),
        trunk_margin=support_margin(trunk, feet, contact),
        forward_speed=forward_speed(clip),
        yaw_rate=yaw_rates(clip),
        skating=step,
        skating_mask=raw[1:] & raw[:-1],
        penetration=torch.relu(-clip.foot_height),
        joint_excess=excess,
    )
