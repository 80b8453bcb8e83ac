"""Statistics of a prepared dataset that the stages above read (the AMP commands of each gait)."""

from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.utils import rotations as rot


def forward_speed(clip: MotionClip) -> Tensor:
    """Forward speed (T,) m/s of each frame in the heading frame of the frame before it (row 0 repeats row 1).

    The heading is the yaw of the body x axis (the first column of the rotation, as the generator's
    state reads it, :func:`quadgen.models.state.heading_of`), and the operations are those of
    :func:`quadgen.models.state.sequence_velocity`, so both give the same bits."""
    if clip.num_frames <= 1:
        return torch.zeros(clip.num_frames, dtype=clip.root_pos.dtype)
    sixd = rot.quat_to_6d(clip.root_quat)
    yaw = torch.atan2(sixd[:-1, 1], sixd[:-1, 0])
    cos, sin = torch.cos(yaw), -torch.sin(yaw)
    dx = clip.root_pos[1:, 0] - clip.root_pos[:-1, 0]
    dy = clip.root_pos[1:, 1] - clip.root_pos[:-1, 1]
    v = (cos * dx - sin * dy) / (1.0 / clip.fps)
    return torch.cat([v[:1], v])


def gait_velocity_ranges(dataset, splits: Sequence[str] = ("train",), quantiles=(0.1, 0.9)) -> dict[str, tuple[float, float]]:
    """Forward-speed range (m/s, heading frame) of each gait's frames (quantiles)."""
    out = {}
    for g in dataset.gaits:
        vs = [forward_speed(s.clip) for sp in splits for s in dataset.segments_for(g, sp)]
        if not vs:
            continue
        v = torch.cat(vs)
        out[g] = (round(float(torch.quantile(v, quantiles[0])), 4), round(float(torch.quantile(v, quantiles[1])), 4))
    return out
