"""Control data for the mocap-vs-generated AMP experiment (issue 13).

"Generated data beats mocap" can mean "a better generator" or only "more
speeds": the generated arm covers a gait's whole speed range while its few
mocap clips cover a narrow band. Two controls separate the two:

* :func:`time_scaled_clips`: the gait's own training mocap replayed faster or
  slower (factor k: every pose is reached k times as fast, so the trunk's
  speed, its angular velocity and the joint velocities scale by k, the stride
  length stays). It adds speeds without adding anything a generator could
  know; the same trick is RSMT's time-scaling augmentation.
* :func:`linear_inbetween`: the crudest in-between between the same start
  and end frames as a generated clip, every quantity interpolated linearly
  (the root quaternion by slerp) over the same number of frames (the "LERP"
  baseline of in-betweening papers, e.g. Harvey et al. 2020).

Every frame they produce is marked synthetic.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import torch

from quadgen.data.clip import MotionClip
from quadgen.utils import rotations as rot


def time_scaled(clip: MotionClip, factor: float) -> MotionClip:
    """``clip`` played ``factor`` times as fast: the same frames at ``factor`` x its frame rate.

    Not resampled back to the source rate: interpolating would smooth the
    data's velocities, and the AMP motion library interpolates clips of any
    rate to policy-step pairs anyway."""
    if not factor > 0:
        raise ValueError(f"{clip.name}: time-scale factor must be positive, got {factor}")
    return clip.replace(fps=clip.fps * float(factor), name=f"{clip.name}@x{factor:g}",
                        synthetic=torch.ones(clip.num_frames, dtype=torch.bool),
                        meta={**clip.meta, "control": "timescaled", "time_scale": float(factor),
                              "source_clip": clip.name})


def time_scaled_clips(clips: Iterable[MotionClip], factors: Sequence[float],
                      min_duration_s: float = 0.0) -> list[MotionClip]:
    """Every clip at every factor (those shorter than ``min_duration_s`` after scaling are dropped)."""
    out = [time_scaled(c, k) for c in clips for k in factors]
    return [c for c in out if c.duration >= min_duration_s]


def linear_inbetween(clip: MotionClip) -> MotionClip:
    """An in-between of ``clip``'s length from its first to its last frame, interpolated linearly."""
    n = clip.num_frames
    w = torch.linspace(0.0, 1.0, n, dtype=torch.float64)
    col = w.unsqueeze(-1)
    root_pos = clip.root_pos[0] * (1 - col) + clip.root_pos[-1] * col
    joint_pos = clip.joint_pos[0] * (1 - col) + clip.joint_pos[-1] * col
    quat = rot.slerp(clip.root_quat[0].expand(n, 4), clip.root_quat[-1].expand(n, 4), w)
    return MotionClip(name=f"{clip.name}-lerp", robot=clip.robot, fps=clip.fps, root_pos=root_pos,
                      root_quat=quat, joint_pos=joint_pos, source=clip.source, licence=clip.licence,
                      synthetic=torch.ones(n, dtype=torch.bool),
                      meta={"control": "lerp", "source_clip": clip.name})
