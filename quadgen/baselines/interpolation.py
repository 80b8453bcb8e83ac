"""Trivial in-between baselines: linear interpolation and hold-last-frame.

Every learned in-between method has to beat these to earn its place
(Harvey et al. 2020, "Robust Motion In-betweening", report the same two
rows beside their learned models). Both are
:data:`quadgen.metrics.inbetween.Model` callables, so they are scored by the
very code that scores the generator and RSMT.

* :func:`linear_interpolation`: from the last context frame ``s^0`` to the
  target ``s^n``, frame ``k`` (``1..n``) at ``alpha = k / n``: root position
  lerped, root orientation slerped (shortest arc), joint angles lerped. The
  last frame equals the target exactly.
* :func:`hold_last_frame`: every generated frame is the last context frame
  (zero velocity), the lower bound of any method that moves at all.
"""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.models import state as st
from quadgen.utils import rotations as rot


def _check(context: Tensor, target: Tensor, n_frames: int) -> None:
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1, got {n_frames}")
    if context.dim() != 3 or context.shape[-1] != st.STATE_DIM:
        raise ValueError(f"context must be (B, C, {st.STATE_DIM}), got {tuple(context.shape)}")
    if target.shape != (context.shape[0], st.STATE_DIM):
        raise ValueError(f"target must be ({context.shape[0]}, {st.STATE_DIM}), got {tuple(target.shape)}")


def interpolate_states(start: Tensor, target: Tensor, alpha: Tensor) -> Tensor:
    """States (B, n, 21) between ``start`` (B, 21) and ``target`` (B, 21) at fractions ``alpha`` (n,)."""
    a = alpha.to(start.dtype).view(1, -1, 1)
    s0, s1 = start.unsqueeze(1), target.unsqueeze(1)
    pos = s0[..., st.ROOT_POS] + a * (s1[..., st.ROOT_POS] - s0[..., st.ROOT_POS])
    joints = s0[..., st.JOINTS] + a * (s1[..., st.JOINTS] - s0[..., st.JOINTS])
    q0 = rot.sixd_to_quat(start[..., st.ROOT_ROT6D]).unsqueeze(1).expand(-1, a.shape[1], -1)
    q1 = rot.sixd_to_quat(target[..., st.ROOT_ROT6D]).unsqueeze(1).expand(-1, a.shape[1], -1)
    quat = rot.slerp(q0, q1, a.squeeze(-1).expand(start.shape[0], -1))
    return torch.cat([pos, rot.quat_to_6d(quat), joints], dim=-1)


def linear_interpolation(context: Tensor, target: Tensor, n_frames: int, gait: str | None = None) -> Tensor:
    """Lerp / slerp from the last context frame to the target: (B, n_frames, 21); ``gait`` is ignored."""
    _check(context, target, n_frames)
    alpha = torch.arange(1, n_frames + 1, dtype=context.dtype, device=context.device) / n_frames
    return interpolate_states(context[:, -1], target, alpha)


def hold_last_frame(context: Tensor, target: Tensor, n_frames: int, gait: str | None = None) -> Tensor:
    """The last context frame repeated: (B, n_frames, 21); ``target`` and ``gait`` are ignored."""
    _check(context, target, n_frames)
    return context[:, -1:].expand(-1, n_frames, -1).clone()
