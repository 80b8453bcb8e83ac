"""Toe targets and the ground (steps 4 and 5 of :mod:`quadgen.data.retarget`)."""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.data.formats.dog_keypoints import LEG_KEYPOINTS


def toe_targets(p: Tensor, centre: Tensor, R: Tensor, leg_root: Tensor, lateral_offset: float,
                toe_height: str) -> Tensor:
    """World toe targets (T, 4, 3): each dog leg vector (limb root -> toe) placed at the robot's leg root.

    ``p`` (T, 27, 3) scaled keypoints, ``centre`` (T, 3) and ``R`` (T, 3, 3) the trunk frame (body ->
    world), ``leg_root`` (4, 3) the robot's thigh joints in the body frame, moved outwards by
    ``lateral_offset``. ``toe_height`` 'dog' keeps the scaled dog toe's own height (contacts stay on
    the ground whatever the root choice), 'leg' takes it from the leg root plus the dog's leg vector.
    """
    leg_root_b = leg_root.clone()                                                   # (4, 3)
    side = torch.sign(leg_root_b[:, 1])
    leg_root_b[:, 1] += side * lateral_offset
    leg_root_w = centre.unsqueeze(1) + torch.einsum("tij,lj->tli", R, leg_root_b)   # (T, 4, 3)
    limb_idx = [a for a, _ in LEG_KEYPOINTS]
    toe_idx = [b for _, b in LEG_KEYPOINTS]
    targets = leg_root_w + (p[:, toe_idx] - p[:, limb_idx])
    if toe_height == "dog":
        targets[..., 2] = p[:, toe_idx, 2]
    elif toe_height != "leg":
        raise ValueError(f"RetargetConfig.toe_height must be 'dog' or 'leg', got {toe_height!r}")
    return targets


def ground_shift(targets: Tensor, foot_radius: float, quantile: float) -> float:
    """Height (m) to add to everything so that the ground, the ``quantile`` quantile of the per-frame
    lowest toe target (robust to flight phases and to single low outliers), sits one toe radius
    below the toe centres."""
    lowest = targets[..., 2].min(dim=1).values
    ground = float(torch.quantile(lowest, quantile))
    return foot_radius - ground


def raised(x: Tensor, height: float) -> Tensor:
    """A copy of the points ``x`` (..., 3) moved up by ``height``."""
    x = x.clone()
    x[..., 2] += height
    return x
