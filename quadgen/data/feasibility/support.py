"""Signed distance of a ground point to the support polygon of the feet that are down.

The support polygon is the convex hull of the horizontal positions of the feet in contact
(at most four). Batched over frames without building hulls one by one:

* a point is *inside* when it lies in a triangle of three feet down, edges included (in the
  plane every point of a convex hull lies in a triangle of its vertices: Caratheodory's theorem);
  on the boundary the distance below is 0, so the sign does not matter there;
* a pair of feet down is a *hull edge* when every other foot down lies on one side of the line
  through them;
* the distance to the polygon's boundary is the smallest distance to a hull edge (with one foot
  down: to that foot).

:func:`support_margin` is that distance, positive inside and negative outside. With two feet down
the polygon is a segment without an inside, so the margin is minus the distance to the segment;
with one foot minus the distance to it; with none it is NaN (unsupported).
"""

from __future__ import annotations

import itertools
import math

import torch
from torch import Tensor

#: the six pairs and four triangles of four feet
PAIRS = tuple(itertools.combinations(range(4), 2))
TRIANGLES = tuple(itertools.combinations(range(4), 3))


def _cross(o: Tensor, a: Tensor, b: Tensor) -> Tensor:
    """z of (a - o) x (b - o), broadcast over leading dimensions of (..., 2) points."""
    return (a[..., 0] - o[..., 0]) * (b[..., 1] - o[..., 1]) - (a[..., 1] - o[..., 1]) * (b[..., 0] - o[..., 0])


def segment_distance(point: Tensor, a: Tensor, b: Tensor) -> Tensor:
    """Distance (...) of points (..., 2) to the segments a-b (..., 2); a point when a == b."""
    ab = b - a
    length2 = (ab * ab).sum(-1)
    t = ((point - a) * ab).sum(-1) / length2.clamp_min(1e-18)
    t = torch.where(length2 > 0, t.clamp(0.0, 1.0), torch.zeros_like(t))
    return (point - (a + t.unsqueeze(-1) * ab)).norm(dim=-1)


def inside_support(point: Tensor, feet: Tensor, down: Tensor) -> Tensor:
    """(...) bool: the point (..., 2) lies in a (closed, non-degenerate) triangle of three feet (..., 4, 2) that are ``down`` (..., 4).

    Closed, because a point on a diagonal of four feet is on an edge of every one of their triangles."""
    inside = torch.zeros(point.shape[:-1], dtype=torch.bool, device=point.device)
    for i, j, k in TRIANGLES:
        a, b, c = feet[..., i, :], feet[..., j, :], feet[..., k, :]
        area = _cross(a, b, c)
        s1, s2, s3 = _cross(a, b, point), _cross(b, c, point), _cross(c, a, point)
        closed = ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
        inside |= closed & (area != 0) & down[..., i] & down[..., j] & down[..., k]
    return inside


def support_margin(point: Tensor, feet: Tensor, down: Tensor, eps: float = 1e-12) -> Tensor:
    """Signed distance (...) m of points (..., 2) to the support polygon of ``feet`` (..., 4, 2) where ``down`` (..., 4).

    Positive inside the polygon, negative outside, NaN with no foot down (module docstring)."""
    down = down.to(torch.bool)
    n_down = down.sum(-1)
    best = torch.full(point.shape[:-1], math.inf, dtype=point.dtype, device=point.device)
    for i, j in PAIRS:
        a, b = feet[..., i, :], feet[..., j, :]
        side = [_cross(a, b, feet[..., k, :]) for k in range(4) if k not in (i, j)]
        others = [down[..., k] for k in range(4) if k not in (i, j)]
        left = torch.stack([(s >= -eps) | ~o for s, o in zip(side, others)]).all(0)
        right = torch.stack([(s <= eps) | ~o for s, o in zip(side, others)]).all(0)
        edge = down[..., i] & down[..., j] & (left | right)
        best = torch.where(edge, torch.minimum(best, segment_distance(point, a, b)), best)
    single = (point.unsqueeze(-2) - feet).norm(dim=-1)  # (..., 4)
    one_foot = torch.where(down, single, torch.full_like(single, math.inf)).min(-1).values
    best = torch.where(n_down == 1, one_foot, best)
    margin = torch.where(inside_support(point, feet, down), best, -best)
    return torch.where(n_down == 0, torch.full_like(margin, math.nan), margin)
