"""Toe contacts and their pinning (step 6 of :mod:`quadgen.data.retarget`).

Contact masks are (T, L) bool over frames and legs; a *run* is a stretch of consecutive
contact frames of one leg. Everything is batched over the runs of all legs (ids per run,
scatter and index sums), with no loop over frames.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor


def horizontal_speed(x: Tensor, fps: float) -> Tensor:
    """Central-difference horizontal speed of (T, L, 3) tracks, (T, L)."""
    if x.shape[0] < 2:
        return torch.zeros(x.shape[:2], dtype=x.dtype)
    v = torch.empty_like(x[..., :2])
    v[1:-1] = (x[2:, :, :2] - x[:-2, :, :2]) * (0.5 * fps)
    v[0] = (x[1, :, :2] - x[0, :, :2]) * fps
    v[-1] = (x[-1, :, :2] - x[-2, :, :2]) * fps
    return v.norm(dim=-1)


def contact_runs(mask: Tensor, min_frames: int) -> Tensor:
    """Drop contact runs shorter than ``min_frames``; mask (T, L) bool."""
    T, L = mask.shape
    if T == 0:
        return mask
    start = mask & torch.cat([torch.ones(1, L, dtype=torch.bool), ~mask[:-1]], dim=0)
    run = torch.cumsum(start.long(), dim=0)                     # run number per leg (1-based)
    ids = (run + torch.arange(L).unsqueeze(0) * (T + 1)) * mask.long()  # 0 = not in contact
    counts = torch.zeros(L * (T + 1) + 1, dtype=torch.long).scatter_add_(0, ids.reshape(-1), torch.ones(T * L, dtype=torch.long))
    keep = counts[ids] >= min_frames
    return mask & keep


def detect_contacts(targets: Tensor, fps: float, foot_radius: float, max_height: float, max_speed: float,
                    min_frames: int) -> Tensor:
    """(T, 4) bool: toe targets (T, 4, 3) less than ``max_height`` above the ground (toe centres at
    ``foot_radius``) and slower than ``max_speed`` horizontally, in runs of at least ``min_frames``."""
    height = targets[..., 2] - foot_radius
    speed = horizontal_speed(targets, fps)
    contact = (height < max_height) & (speed < max_speed)
    return contact_runs(contact, min_frames)


def segment_mean(values: Tensor, mask: Tensor) -> Tensor:
    """Per contact run mean of ``values`` (T, L, D) over the run; (T, L, D), zero outside runs."""
    T, L, D = values.shape
    start = mask & torch.cat([torch.ones(1, L, dtype=torch.bool), ~mask[:-1]], dim=0)
    run = torch.cumsum(start.long(), dim=0)
    ids = ((run + torch.arange(L).unsqueeze(0) * (T + 1)) * mask.long()).reshape(-1)
    n = L * (T + 1) + 1
    sums = torch.zeros(n, D, dtype=values.dtype).index_add_(0, ids, values.reshape(-1, D))
    counts = torch.zeros(n, dtype=values.dtype).index_add_(0, ids, torch.ones(T * L, dtype=values.dtype))
    mean = sums / counts.clamp_min(1.0).unsqueeze(-1)
    return mean[ids].reshape(T, L, D) * mask.unsqueeze(-1)


def blend_offsets(delta: Tensor, mask: Tensor, blend: int) -> Tensor:
    """Spread the contact offsets ``delta`` (T, L, D) (valid where mask) into the
    neighbouring swing frames with a raised-cosine ramp of up to ``blend``
    frames, never more than half of the swing gap, so ramps never overlap."""
    T, L, _ = delta.shape
    if blend <= 0 or T == 0:
        return delta * mask.unsqueeze(-1)
    t = torch.arange(T).unsqueeze(1).expand(T, L)
    prev = torch.cummax(torch.where(mask, t, torch.full_like(t, -1)), dim=0).values
    nxt = torch.flip(torch.cummin(torch.flip(torch.where(mask, t, torch.full_like(t, T)), [0]), dim=0).values, [0])
    gap = (nxt - prev - 1).clamp_min(0)
    width = torch.minimum(torch.full_like(gap, blend), gap // 2).to(delta.dtype)
    # Ends of the take: no partner contact on one side, the whole blend is allowed.
    width = torch.where((prev < 0) | (nxt >= T), torch.full_like(width, float(blend)), width)
    d_prev = (t - prev).to(delta.dtype)
    d_next = (nxt - t).to(delta.dtype)

    def ramp(d: Tensor) -> Tensor:
        w = 0.5 * (1.0 + torch.cos(math.pi * d / (width + 1.0)))
        return torch.where(d <= width, w, torch.zeros_like(w))

    w_prev = torch.where(prev >= 0, ramp(d_prev), torch.zeros_like(d_prev))
    w_next = torch.where(nxt < T, ramp(d_next), torch.zeros_like(d_next))
    idx_prev = prev.clamp(0, T - 1)
    idx_next = nxt.clamp(0, T - 1)
    lidx = torch.arange(L).unsqueeze(0).expand(T, L)
    out = w_prev.unsqueeze(-1) * delta[idx_prev, lidx] + w_next.unsqueeze(-1) * delta[idx_next, lidx]
    return torch.where(mask.unsqueeze(-1), delta, out)


def pin_contacts(targets: Tensor, contact: Tensor, foot_radius: float, pin_height: bool, blend_frames: int) -> Tensor:
    """Toe targets (T, 4, 3) held still over each contact run: the horizontal target is its mean over
    the run (and, with ``pin_height``, the height the ground's, ``foot_radius``), blended into up to
    ``blend_frames`` swing frames on either side so the swing stays smooth."""
    pinned = segment_mean(targets, contact)
    if pin_height:
        pinned[..., 2] = torch.where(contact, torch.full_like(pinned[..., 2], foot_radius), pinned[..., 2])
    delta = torch.where(contact.unsqueeze(-1), pinned - targets, torch.zeros_like(targets))
    return targets + blend_offsets(delta, contact, blend_frames)
