"""Resampling clips to another frame rate or to arbitrary times.

Sources come at 30, 59.6 (FrameDuration 0.01677), 60 and 24 fps while
training and simulation want one fixed rate, and AMP motion loaders sample
states at arbitrary continuous times. Both go through one batched
interpolator, :func:`resample_times`: all sample times at once, the two
neighbouring frames gathered by index, then

* linear interpolation of root position and joint angles (exact for
  piecewise-linear motion, in particular constant velocity);
* slerp of the root quaternion (exact for a constant angular velocity
  between frames, which a component-wise lerp is not: it shortens the
  quaternion and bends the rotation axis in time);
* nearest frame for the boolean ``synthetic`` mask, which has no in-between.

Time 0 is the clip's first frame; the last frame is at ``clip.duration``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.utils import rotations as rot

__all__ = ["ClipSample", "resample", "resample_times", "sample_indices"]


class ClipSample(NamedTuple):
    """Interpolated state at sample times of shape S: (*S, 3), (*S, 4), (*S, 12), (*S,)."""

    root_pos: Tensor
    root_quat: Tensor
    joint_pos: Tensor
    synthetic: Tensor


def sample_indices(clip: MotionClip, times: Tensor, clamp: bool = False) -> tuple[Tensor, Tensor, Tensor]:
    """Neighbour frames and blend weight for each time: (i0, i1, w) with x = (1-w) x[i0] + w x[i1].

    Times outside ``[0, duration]`` are an error unless ``clamp`` (then they
    take the first/last frame); a relative slack of 1e-9 absorbs rounding of
    times computed as ``k / fps``.
    """
    times = torch.as_tensor(times, dtype=torch.float64)
    T = clip.num_frames
    u = times * clip.fps
    if not clamp:
        slack = 1e-9 * max(T - 1, 1)
        outside = (u < -slack) | (u > (T - 1) + slack) | ~torch.isfinite(u)
        if outside.any():
            bad = float(times.reshape(-1)[outside.reshape(-1).nonzero()[0]])
            raise ValueError(
                f"{clip.source or clip.name}: sample time {bad} s is outside the clip [0, {clip.duration}] s "
                f"({int(outside.sum())} times outside; pass clamp=True to hold the end frames)"
            )
    u = u.clamp(0.0, float(T - 1))
    if T == 1:
        zero = torch.zeros_like(u, dtype=torch.long)
        return zero, zero, torch.zeros_like(u)
    i0 = u.floor().long().clamp(0, T - 2)
    w = u - i0.to(u.dtype)
    return i0, i0 + 1, w


def resample_times(clip: MotionClip, times: Tensor, clamp: bool = False) -> ClipSample:
    """The clip's state at arbitrary ``times`` (seconds, any shape), batched."""
    i0, i1, w = sample_indices(clip, times, clamp=clamp)
    wv = w.unsqueeze(-1)
    root_pos = torch.lerp(clip.root_pos[i0], clip.root_pos[i1], wv)
    joint_pos = torch.lerp(clip.joint_pos[i0], clip.joint_pos[i1], wv)
    root_quat = rot.slerp(clip.root_quat[i0], clip.root_quat[i1], w)
    # Nearest frame, halves going to the later one (torch.round would go to even).
    nearest = torch.where(w >= 0.5, i1, i0)
    return ClipSample(root_pos, root_quat, joint_pos, clip.synthetic[nearest])


def resample(clip: MotionClip, fps: float, *, keep_end: bool = False) -> MotionClip:
    """The clip at a new frame rate ``fps``.

    Frames are at ``k / fps`` for every k with ``k / fps <= duration``, so the
    first frame is always kept and the last one when the duration is a
    multiple of the new period (never extrapolated past it). With
    ``keep_end=True`` the frame count is rounded instead and the rate is
    adjusted slightly so the last frame lands exactly on the clip's end;
    ``meta['resample_fps_requested']`` records the asked-for rate then.
    ``meta['source_fps']`` keeps the rate of the original source across
    repeated resampling.
    """
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"{clip.source or clip.name}: target fps must be positive and finite, got {fps}")
    span = clip.duration * fps
    meta = dict(clip.meta)
    meta.setdefault("source_fps", clip.fps)
    new_fps = float(fps)
    if keep_end and clip.num_frames > 1:
        n = max(int(round(span)), 1) + 1
        new_fps = (n - 1) / clip.duration
        meta["resample_fps_requested"] = float(fps)
    else:
        n = int(math.floor(span + 1e-6)) + 1
    times = torch.arange(n, dtype=torch.float64) / new_fps
    if not keep_end:
        times = times.clamp(max=clip.duration)
    sample = resample_times(clip, times, clamp=keep_end)
    return MotionClip(
        name=clip.name,
        robot=clip.robot,
        fps=new_fps,
        root_pos=sample.root_pos,
        root_quat=sample.root_quat,
        joint_pos=sample.joint_pos,
        source=clip.source,
        licence=clip.licence,
        synthetic=sample.synthetic,
        meta=meta,
    )
