"""Joint smoothing that keeps pinned feet still, and the limit clamp (step 8 of :mod:`quadgen.data.retarget`)."""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.data.retargeting.contacts import blend_offsets


def keep_contact_angles(q: Tensor, q_smooth: Tensor, contact: Tensor, blend_frames: int) -> Tensor:
    """Joint angles (T, 12): a leg's exact IK angles ``q`` while its foot is in contact (``contact``
    (T, 4)), the smoothed ``q_smooth`` in swing, blended over ``blend_frames``; so smoothing cannot
    make pinned feet slide."""
    T = q.shape[0]
    ones = torch.ones(T, 4, 1, dtype=torch.float64)
    w = blend_offsets(ones, contact, blend_frames)          # (T, 4, 1), 1 in contact
    w = w.expand(T, 4, 3).reshape(T, 12)
    return w * q + (1.0 - w) * q_smooth


def clamp_to_limits(q: Tensor, lower: Tensor, upper: Tensor) -> tuple[Tensor, Tensor]:
    """Joint angles (T, 12) clamped to [``lower``, ``upper``], and each joint-frame's excess beyond
    them before the clamp (T, 12): the retarget asked for it (IK clamps its own solutions; smoothing
    can overshoot again). After the clamp the clip is within the limits by construction."""
    excess = torch.maximum(q - upper, lower - q).clamp_min(0.0)            # (T, 12)
    return torch.maximum(torch.minimum(q, upper), lower), excess
