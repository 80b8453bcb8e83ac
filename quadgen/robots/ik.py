"""Closed-form, batched leg inverse kinematics for toe targets in the body frame.

Used by retargeting (toe keypoints of a dog -> robot joint angles) and anywhere
a foot position must become joint angles. One leg is a hip-abduction joint
followed by a planar two-link leg (thigh, calf) whose plane is offset sideways
from the hip axis. Writing the leg in product-of-exponentials form (Murray, Li
& Sastry 1994, "A Mathematical Introduction to Robotic Manipulation", ch. 3)
with the zero-angle screw axes taken from the URDF,

    toe(q) = p_h + R(a, q1) [ v1 + R(b, q2) [ v2 + R(b', q3) v3 ] ],

where ``a`` is the hip axis, ``b`` the thigh axis (``b' = +-b`` the calf axis,
parallel to it, ``a`` perpendicular to ``b``), ``v1`` hip->thigh joint, ``v2``
thigh->knee, ``v3`` knee->toe at zero angles, gives the solution in closed form
as two rotation subproblems in the manner of Paden and Kahan (Murray et al.,
sec. 3.3): "rotate to a given distance" for the calf, "rotate one vector onto
another" for the hip and the thigh:

1. Rotations about ``b`` keep a vector's ``b`` component, so the toe's lateral
   distance ``L = (toe - p_h).b`` is a constant of the leg. In the plane
   perpendicular to ``a`` the hip turns the leg vector ``(L, f_c)`` into the
   target's ``(d_b, d_c)``: ``f_c = +-sqrt(d_b^2 + d_c^2 - L^2)``, and ``q1`` is
   the angle between the two (two branches: leg below / above the hip).
2. In the leg plane (basis ``c = a x b``, ``a``) the thigh and calf form a
   planar two-link arm from the thigh joint to the target; the law of cosines
   gives the calf angle (two branches: knee backwards / forwards), then the
   thigh angle follows from the direction to the target.
3. All four branch combinations are wrapped into (``angle + 2 pi k``) and then
   clamped to the joint limits; the one with the smallest toe error after
   clamping wins, ties (within 1 um) going to the one nearest ``initial`` or,
   without it, the standing pose. The calf limits of these robots admit only
   the knee-backwards branch. Both hip branches fit the hip limits only when
   the toe is close to the hip in the plane normal to the hip axis (closer
   than about 0.24 m for the AlienGo, 0.12 m for the A1: a folded leg or a
   thigh near horizontal): there both
   solutions are exact and ``initial`` decides; for a toe well below the hip
   (all locomotion) the solution is unique.
4. A few projected Levenberg-Marquardt steps (analytic Jacobian
   ``J_i = w_i x (toe - p_i)``) then lower the error where clamping moved the
   toe, keeping each step only where it helps.

Unreachable targets (too far, too close, or outside the limits) therefore end
at the nearest point found on the reachable set: the law-of-cosines argument is
clipped to [-1, 1] (fully stretched or folded leg pointing at the target) and
``sqrt`` of a negative is taken as 0, so the result is always finite and
inside the limits. The returned residual is the toe error of the returned
angles measured by the full URDF forward kinematics. The solver runs in
float64 internally and is not meant to be differentiated through.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import torch
from torch import Tensor

from quadgen.robots.kinematics import RobotKinematics
from quadgen.robots.spec import get_kinematics
from quadgen.robots.spec import RobotSpec, get_robot

_TWO_PI = 2.0 * math.pi
_TIE_TOL = 1e-6  # m: candidates this close to the best count as equally good


class _LegModel(NamedTuple):
    p_h: Tensor   # (4, 3) hip joint point, body frame, zero angles
    w: Tensor     # (4, 3, 3) unit screw axes (hip, thigh, calf)
    v1: Tensor    # (4, 3) hip joint -> thigh joint
    v2: Tensor    # (4, 3) thigh joint -> knee joint
    v3: Tensor    # (4, 3) knee joint -> toe
    lat: Tensor   # (4,) L = (toe - p_h) . b
    s3: Tensor    # (4,) +-1: calf axis = s3 * thigh axis
    a: Tensor     # (4, 3)
    b: Tensor     # (4, 3)
    c: Tensor     # (4, 3) a x b
    k2: Tensor    # (4, 2) v2 in (c, a) coordinates
    e2: Tensor    # (4, 2) v3 in (c, a) coordinates
    lower: Tensor  # (4, 3)
    upper: Tensor  # (4, 3)
    default: Tensor  # (4, 3)
    kin: RobotKinematics


def _resolve(robot: str | RobotSpec) -> tuple[RobotSpec, RobotKinematics]:
    if isinstance(robot, RobotSpec):
        try:
            if get_robot(robot.name) is robot:
                return robot, get_kinematics(robot.name)
        except ValueError:
            pass
        return robot, RobotKinematics.from_spec(robot)
    return get_robot(robot), get_kinematics(robot)


@functools.lru_cache(maxsize=None)
def _leg_model(spec: RobotSpec) -> _LegModel:
    _, kin = _resolve(spec)
    pts, axes = kin.joint_axes_zero()
    pts, axes = pts.reshape(4, 3, 3), axes.reshape(4, 3, 3)
    toe0 = kin.foot_positions_base(torch.zeros(12, dtype=torch.float64))
    a, b, bc = axes[:, 0], axes[:, 1], axes[:, 2]
    if (a * b).sum(-1).abs().max() > 1e-9:
        raise ValueError(f"{spec.name}: hip axis not perpendicular to thigh axis; closed-form IK does not apply")
    if torch.linalg.cross(b, bc).norm(dim=-1).max() > 1e-9:
        raise ValueError(f"{spec.name}: calf axis not parallel to thigh axis; closed-form IK does not apply")
    c = torch.linalg.cross(a, b)
    v1 = pts[:, 1] - pts[:, 0]
    v2 = pts[:, 2] - pts[:, 1]
    v3 = toe0 - pts[:, 2]
    plane = lambda v: torch.stack([(v * c).sum(-1), (v * a).sum(-1)], -1)  # noqa: E731
    return _LegModel(
        p_h=pts[:, 0], w=axes, v1=v1, v2=v2, v3=v3,
        lat=((toe0 - pts[:, 0]) * b).sum(-1), s3=torch.sign((bc * b).sum(-1)),
        a=a, b=b, c=c, k2=plane(v2), e2=plane(v3),
        lower=spec.lower.reshape(4, 3), upper=spec.upper.reshape(4, 3),
        default=spec.default_joint_pos.reshape(4, 3), kin=kin,
    )


def _rotate_axis(axis: Tensor, angle: Tensor, v: Tensor) -> Tensor:
    """Rodrigues' formula, rotating ``v`` about unit ``axis`` by ``angle``."""
    cs, sn = torch.cos(angle).unsqueeze(-1), torch.sin(angle).unsqueeze(-1)
    return v * cs + torch.linalg.cross(axis.expand_as(v), v) * sn + axis * (axis * v).sum(-1, keepdim=True) * (1 - cs)


def _leg_fk(m: _LegModel, q: Tensor, jacobian: bool = False):
    """Toe positions (..., 4, 3) of leg angles q (..., 4, 3); optional Jacobian (..., 4, 3, 3)."""
    w1, w2, w3 = m.w[:, 0], m.w[:, 1], m.w[:, 2]
    q1, q2, q3 = q.unbind(-1)
    y = m.v2 + _rotate_axis(w3, q3, m.v3.expand(q.shape))
    z = m.v1 + _rotate_axis(w2, q2, y)
    toe = m.p_h + _rotate_axis(w1, q1, z)
    if not jacobian:
        return toe
    om2 = _rotate_axis(w1, q1, w2.expand(q.shape))
    om3 = _rotate_axis(w1, q1, _rotate_axis(w2, q2, w3.expand(q.shape)))
    p2 = m.p_h + _rotate_axis(w1, q1, m.v1.expand(q.shape))
    p3 = p2 + _rotate_axis(w1, q1, _rotate_axis(w2, q2, m.v2.expand(q.shape)))
    cols = [
        torch.linalg.cross(w1.expand(q.shape), toe - m.p_h),
        torch.linalg.cross(om2, toe - p2),
        torch.linalg.cross(om3, toe - p3),
    ]
    return toe, torch.stack(cols, dim=-1)


def _wrap_clamp(q: Tensor, lower: Tensor, upper: Tensor) -> Tensor:
    """Pick ``q + 2 pi k`` nearest the middle of the limits, then clamp.

    For intervals up to 2 pi wide this is the representative inside the limits
    when one exists, else the one nearest to them."""
    mid = 0.5 * (lower + upper)
    q = q + _TWO_PI * torch.round((mid - q) / _TWO_PI)
    return torch.maximum(torch.minimum(q, upper), lower)


def _angle_diff(a: Tensor, b: Tensor) -> Tensor:
    return torch.remainder(a - b + math.pi, _TWO_PI) - math.pi


def _analytic_candidates(m: _LegModel, target: Tensor) -> Tensor:
    """All 4 branch combinations, shape (..., 4 cand, 4 legs, 3), unclamped."""
    d = target - m.p_h
    da, db, dc = (d * m.a).sum(-1), (d * m.b).sum(-1), (d * m.c).sum(-1)
    r2 = db * db + dc * dc
    fmag = torch.sqrt(torch.clamp_min(r2 - m.lat * m.lat, 0.0))
    o_c, o_a = (m.v1 * m.c).sum(-1), (m.v1 * m.a).sum(-1)
    kc, ka = m.k2.unbind(-1)
    ec, ea = m.e2.unbind(-1)
    kn, en = m.k2.norm(dim=-1), m.e2.norm(dim=-1)
    th_k, th_e = torch.atan2(ka, kc), torch.atan2(ea, ec)
    out = []
    for sigma in (-1.0, 1.0):
        fc = sigma * fmag
        q1 = torch.atan2(dc, db) - torch.atan2(fc, m.lat)
        tc, ta = fc - o_c, da - o_a
        cosarg = ((tc * tc + ta * ta - kn * kn - en * en) / (2.0 * kn * en)).clamp(-1.0, 1.0)
        base = torch.acos(cosarg)
        for tau in (-1.0, 1.0):
            phi = tau * base + th_k - th_e
            # k + R(phi) e in (c, a) coordinates
            rc = kc + torch.cos(phi) * ec - torch.sin(phi) * ea
            ra = ka + torch.sin(phi) * ec + torch.cos(phi) * ea
            q2 = torch.atan2(ta, tc) - torch.atan2(ra, rc)
            q3 = m.s3 * phi
            out.append(torch.stack([q1, q2, q3], dim=-1))
    return torch.stack(out, dim=-3)


def _refine(m: _LegModel, q: Tensor, target: Tensor, iters: int) -> Tensor:
    """Projected Levenberg-Marquardt on each leg; a step is kept only where it
    lowers the toe error (per-leg damping: /3 on success, x10 on failure)."""
    lam = torch.full(q.shape[:-1], 1e-4, dtype=q.dtype, device=q.device)
    toe, jac = _leg_fk(m, q, jacobian=True)
    err = target - toe
    cost = (err * err).sum(-1)
    eye = torch.eye(3, dtype=q.dtype, device=q.device)
    for _ in range(iters):
        if not bool((cost > 1e-24).any()):  # every toe already within 1e-12 m
            break
        jt = jac.transpose(-1, -2)
        lhs = jt @ jac + lam[..., None, None] * eye
        step = torch.linalg.solve(lhs, (jt @ err.unsqueeze(-1))).squeeze(-1)
        q_new = torch.maximum(torch.minimum(q + step, m.upper), m.lower)
        toe_new, jac_new = _leg_fk(m, q_new, jacobian=True)
        err_new = target - toe_new
        cost_new = (err_new * err_new).sum(-1)
        ok = cost_new < cost
        q = torch.where(ok[..., None], q_new, q)
        jac = torch.where(ok[..., None, None], jac_new, jac)
        err = torch.where(ok[..., None], err_new, err)
        cost = torch.where(ok, cost_new, cost)
        lam = torch.where(ok, lam / 3.0, lam * 10.0).clamp(1e-9, 1e3)
    return q


def solve_leg_ik(
    robot_name_or_spec: str | RobotSpec,
    foot_pos_base: Tensor,
    initial: Tensor | None = None,
    refine_iters: int = 6,
) -> tuple[Tensor, Tensor]:
    """Joint angles that put the toes at ``foot_pos_base``.

    Args:
        robot_name_or_spec: 'aliengo', 'a1', 'laikago' or a :class:`RobotSpec`.
        foot_pos_base: (..., 4, 3) toe targets (FR, FL, RR, RL) in the body frame
            (x forward, z up, origin at the trunk link), as returned by
            ``RobotKinematics.foot_positions_base``.
        initial: optional (..., 12) angles near the wanted solution; only used to
            choose between IK branches that reach the target equally well
            (default: the robot's standing pose).
        refine_iters: Levenberg-Marquardt iterations after the closed form
            (0 disables them).

    Returns:
        joint_pos (..., 12) canonical order, within the limits, finite;
        residual (..., 4) toe error in metres after clamping, by full FK.
    """
    spec, kin = _resolve(robot_name_or_spec)
    if foot_pos_base.shape[-2:] != (4, 3):
        raise ValueError(f"foot_pos_base must be (..., 4, 3), got {tuple(foot_pos_base.shape)}")
    m = _leg_model(spec)
    in_dtype, device = foot_pos_base.dtype, foot_pos_base.device
    if device.type != "cpu":
        m = _LegModel(*[t.to(device) if isinstance(t, Tensor) else t for t in m])
    target = foot_pos_base.to(torch.float64)

    cand = _wrap_clamp(_analytic_candidates(m, target), m.lower, m.upper)  # (..., C, 4, 3)
    res = (_leg_fk(m, cand) - target.unsqueeze(-3)).norm(dim=-1)        # (..., C, 4)
    if initial is None:
        ref = m.default
    else:
        if initial.shape[-1] != 12:
            raise ValueError(f"initial must be (..., 12), got {tuple(initial.shape)}")
        ref = initial.to(device, torch.float64).reshape(initial.shape[:-1] + (4, 3)).unsqueeze(-3)
    dist = _angle_diff(cand, ref).abs().sum(-1)                           # (..., C, 4)
    best = res.min(dim=-2, keepdim=True).values
    dist = torch.where(res <= best + _TIE_TOL, dist, torch.full_like(dist, math.inf))
    pick = dist.argmin(dim=-2, keepdim=True)                               # (..., 1, 4)
    q = cand.gather(-3, pick.unsqueeze(-1).expand(pick.shape + (3,))).squeeze(-3)

    if refine_iters > 0:
        q = _refine(m, q, target, refine_iters)
    joint_pos = q.reshape(q.shape[:-2] + (12,))
    toe = kin.foot_positions_base(joint_pos)
    residual = (toe - target).norm(dim=-1)
    if in_dtype.is_floating_point:
        joint_pos, residual = joint_pos.to(in_dtype), residual.to(in_dtype)
    return joint_pos, residual
