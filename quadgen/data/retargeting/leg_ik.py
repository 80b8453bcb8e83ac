"""Joint angles from the toe targets (step 7 of :mod:`quadgen.data.retarget`)."""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.robots.ik import solve_leg_ik

from quadgen.robots.spec import get_kinematics
from quadgen.utils import rotations as rot


def solve_ik(robot: str, R: Tensor, root_pos: Tensor, targets: Tensor, refine_iters: int) -> tuple[Tensor, Tensor]:
    """Joint angles (T, 12) and toe residuals (T, 4) reaching the world ``targets`` (T, 4, 3) from
    the trunk at ``root_pos`` (T, 3) with orientation ``R`` (T, 3, 3, body -> world).

    The closed form for every frame; the iterative refinement only where a target is out of reach
    (most are reachable and exact already).
    """
    foot_b = torch.einsum("tji,tlj->tli", R, targets - root_pos.unsqueeze(1))
    q, res = solve_leg_ik(robot, foot_b, refine_iters=0)
    if refine_iters > 0:
        bad = (res > 1e-6).any(dim=1)
        if bool(bad.any()):
            q2, res2 = solve_leg_ik(robot, foot_b[bad], initial=q[bad], refine_iters=refine_iters)
            better = (res2 < res[bad]).repeat_interleave(3, dim=1)
            q[bad] = torch.where(better, q2, q[bad])
            res[bad] = torch.minimum(res2, res[bad])
    return q, res


def lift_root_to_clear_ground(robot: str, R: Tensor, root_pos: Tensor, targets: Tensor, q: Tensor, residual: Tensor,
                              fps: float, foot_radius: float, refine_iters: int, passes: int = 2,
                              ) -> tuple[Tensor, Tensor, Tensor, int]:
    """Raise the trunk where a toe of the IK solution ``q`` ends below the ground, and solve again.

    Such a toe belongs to a leg folded to its limit under a low trunk, or a hip at its abduction
    limit. The trunk goes up by the depth, widened and averaged over +-0.1 s so the root stays
    smooth, for up to ``passes`` passes. Returns the new root (T, 3), joint angles (T, 12),
    residuals (T, 4) and the number of frames lifted.
    """
    kin = get_kinematics(robot)
    quat = rot.from_matrix(R)
    T = root_pos.shape[0]
    k = max(1, int(round(0.1 * fps)))
    lifted = torch.zeros(T, dtype=torch.bool)
    for _ in range(passes):
        toes0 = kin.forward(root_pos, quat, q).foot_pos
        depth = (foot_radius - toes0[..., 2]).clamp_min(0.0).max(dim=1).values   # (T,)
        if not bool((depth > 1e-4).any()):
            break
        lift = torch.nn.functional.max_pool1d(depth.view(1, 1, -1), 2 * k + 1, stride=1, padding=k).view(-1)
        lift = torch.nn.functional.avg_pool1d(
            torch.nn.functional.pad(lift.view(1, 1, -1), (k, k), mode="replicate"), 2 * k + 1, stride=1
        ).view(-1)
        lifted |= lift > 1e-4
        root_pos = root_pos.clone()
        root_pos[:, 2] += lift
        q, residual = solve_ik(robot, R, root_pos, targets, refine_iters)
    return root_pos, q, residual, int(lifted.sum())
