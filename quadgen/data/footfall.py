"""Footfall features of contact windows: duty factors, pair agreement, flight, stride period, phases.

Contacts are (T, 4) bool in the canonical foot order **FR, FL, RR, RL**; a batch of windows is
(W, L, 4). The features are those the gait rule of :mod:`quadgen.data.gait` reads (its module
docstring defines each); :mod:`quadgen.metrics.locomotion` measures a policy's gait with the same
quantities.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from quadgen.vocabulary import FOOT_NAMES

FR, FL, RR, RL = range(4)
DIAGONAL_PAIRS = ((FR, RL), (FL, RR))
LATERAL_PAIRS = ((FR, RR), (FL, RL))
GIRDLE_PAIRS = ((FR, FL), (RR, RL))


def smooth_contacts(contacts: Tensor, frames: int) -> Tensor:
    """Running majority over ``frames`` (odd) frames; the ends use the frames available."""
    contacts = torch.as_tensor(contacts, dtype=torch.bool)
    if frames <= 1 or contacts.shape[0] < frames:
        return contacts
    x = contacts.to(torch.float64).T.unsqueeze(0)  # (1, 4, T)
    avg = torch.nn.functional.avg_pool1d(x, frames, stride=1, padding=frames // 2, count_include_pad=False)
    return (avg[0].T > 0.5)


def window_starts(num_frames: int, length: int, hop: int) -> list[int]:
    """Window starts every ``hop`` frames plus one aligned with the end."""
    if num_frames < length:
        return []
    starts = list(range(0, num_frames - length + 1, hop))
    if starts[-1] != num_frames - length:
        starts.append(num_frames - length)
    return starts


# -------------------------------------------------------------- the features
def window_features(windows: Tensor, fps: float, speed: Tensor | None = None) -> dict[str, Tensor]:
    """Features of contact windows (W, L, 4) bool -> dict of (W,) tensors (or (W, 4))."""
    x = windows.to(torch.float64)
    W, L, _ = x.shape
    feats: dict[str, Tensor] = {}
    duty = x.mean(dim=1)  # (W, 4)
    feats["duty"] = duty

    def agreement(pairs):
        return torch.stack([(windows[..., a] == windows[..., b]).to(torch.float64).mean(1) for a, b in pairs]).mean(0)

    feats["diagonal"] = agreement(DIAGONAL_PAIRS)
    feats["lateral"] = agreement(LATERAL_PAIRS)
    feats["girdle"] = agreement(GIRDLE_PAIRS)
    n_down = x.sum(dim=2)  # (W, L)
    feats["flight"] = (n_down == 0).to(torch.float64).mean(1)
    feats["support3"] = (n_down >= 3).to(torch.float64).mean(1)
    feats["mean_support"] = n_down.mean(1)
    if speed is not None:
        feats["speed"] = speed.to(torch.float64).mean(1)

    # touchdowns: contact now, not in the previous frame (frame 0 never counts)
    onset = torch.zeros_like(windows)
    onset[:, 1:] = windows[:, 1:] & ~windows[:, :-1]
    idx = torch.arange(L).view(1, L, 1).expand(W, L, 4)
    last_on = torch.cummax(torch.where(onset, idx, torch.full_like(idx, -1)), dim=1).values  # (W, L, 4)
    prev_on = torch.cat([torch.full_like(last_on[:, :1], -1), last_on[:, :-1]], dim=1)
    valid = onset & (prev_on >= 0)
    intervals = torch.where(valid, (idx - prev_on).to(torch.float64), torch.zeros((), dtype=torch.float64))
    count = valid.sum(dim=(1, 2))
    period = intervals.sum(dim=(1, 2)) / count.clamp_min(1)
    period = torch.where(count > 0, period, torch.full_like(period, math.nan))  # frames
    feats["period_s"] = period / fps

    # phase of each foot's touchdown in FR's stride, circular mean over FR touchdowns
    ref = onset[..., FR] & (last_on >= 0).all(dim=2)  # (W, L)
    delta = (idx - last_on).to(torch.float64)  # frames since each foot last landed
    angle = 2 * math.pi * delta / period.view(W, 1, 1)
    c = torch.where(ref.unsqueeze(-1), torch.cos(angle), torch.zeros((), dtype=torch.float64)).sum(1)
    s = torch.where(ref.unsqueeze(-1), torch.sin(angle), torch.zeros((), dtype=torch.float64)).sum(1)
    phase = torch.remainder(-torch.atan2(s, c) / (2 * math.pi), 1.0)  # (W, 4)
    has_ref = (ref.sum(1) > 0) & torch.isfinite(period)
    phase = torch.where(has_ref.unsqueeze(-1), phase, torch.full_like(phase, math.nan))
    for foot in (FL, RR, RL):
        feats[f"phase_{FOOT_NAMES[foot]}"] = phase[:, foot]
    seq = (phase[:, RL] < phase[:, RR]).to(torch.float64)
    feats["lateral_sequence"] = torch.where(has_ref, seq, torch.full_like(seq, math.nan))
    feats["lifted_foot"] = duty.argmin(dim=1).to(torch.float64)
    return feats


def window_scores(feats: dict[str, Tensor], w: int) -> dict[str, float]:
    """The features of window ``w`` as numbers, ``duty`` as one ``duty_<foot>`` entry per foot."""
    out: dict[str, float] = {}
    for k, v in feats.items():
        if k == "duty":
            for f, name in enumerate(FOOT_NAMES):
                out[f"duty_{name}"] = float(v[w, f])
        else:
            out[k] = float(v[w])
    return out

