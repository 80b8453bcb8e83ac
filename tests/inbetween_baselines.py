"""Reference in-betweeners for the learning tests, in the benchmark's model signature
``(context (B, C, 21), target (B, 21), n_frames, gait) -> (B, n_frames, 21)``.

* hold-last: every frame is the last context frame (the robot does not move);
* linear: root position and joints interpolated linearly from the last context
  frame to the target, root orientation by slerp, frame k of n at k / n (so the
  last frame is the target itself).
"""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.models import state as st
from quadgen.utils import rotations as rot


def hold_last(context: Tensor, target: Tensor, n_frames: int, gait: str | None = None) -> Tensor:
    return context[:, -1:].expand(-1, n_frames, -1).clone()


def linear(context: Tensor, target: Tensor, n_frames: int, gait: str | None = None) -> Tensor:
    start = context[:, -1].double()
    end = target.double()
    w = (torch.arange(1, n_frames + 1, dtype=torch.float64) / n_frames).view(1, -1, 1)      # (1, n, 1)
    p0, q0, j0 = st.unpack_state(start)
    p1, q1, j1 = st.unpack_state(end)
    pos = p0.unsqueeze(1) + w * (p1 - p0).unsqueeze(1)
    joints = j0.unsqueeze(1) + w * (j1 - j0).unsqueeze(1)
    B = start.shape[0]
    quat = rot.slerp(q0.unsqueeze(1).expand(B, n_frames, 4), q1.unsqueeze(1).expand(B, n_frames, 4),
                     w.squeeze(-1).expand(B, n_frames))
    return st.pack_state(pos, quat, joints).to(context.dtype)
