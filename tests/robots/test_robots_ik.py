"""Leg IK: round trips through FK, branch choice, limits, unreachable targets."""

import pytest
import torch

from quadgen.robots.ik import solve_leg_ik

from quadgen.robots.spec import get_kinematics, get_robot

ROBOTS = ["aliengo", "a1", "laikago"]


def _within(q, s):
    return bool(((q >= s.lower - 1e-12) & (q <= s.upper + 1e-12)).all())


def locomotion_poses(name, n, seed):
    """Joint angles of the kind locomotion uses: hips within +-0.5, thigh in
    [-1, 1.6], calf anywhere in its limits, and every toe at least 0.6 leg
    lengths below its hip joint. (With the toe close to the hip's plane the
    leg-below and leg-above hip branches can both reach it exactly; that case
    is covered with ``initial`` below.)"""
    g = torch.Generator().manual_seed(seed)
    s, k = get_robot(name), get_kinematics(name)
    m = 8 * n
    u = torch.rand(m, 4, 3, generator=g, dtype=torch.float64)
    lo, hi = s.lower.reshape(4, 3).clone(), s.upper.reshape(4, 3).clone()
    lo[:, 0], hi[:, 0] = -0.5, 0.5
    lo[:, 1] = torch.maximum(lo[:, 1], torch.tensor(-1.0, dtype=torch.float64))
    hi[:, 1] = torch.minimum(hi[:, 1], torch.tensor(1.6, dtype=torch.float64))
    q = lo + (hi - lo) * u                                             # (m, 4, 3)
    hips = k.joint_axes_zero()[0][0::3]
    leg = (k.foot_positions_base(torch.zeros(12, dtype=torch.float64)) - hips).norm(dim=-1)
    below = hips[:, 2] - k.foot_positions_base(q.reshape(m, 12))[..., 2]  # (m, 4)
    keep = below > 0.6 * leg
    assert (keep.sum(0) >= n).all()
    # legs are independent: take the first n good samples of each leg
    order = torch.argsort((~keep).to(torch.int8), dim=0, stable=True)[:n]  # (n, 4)
    legs = torch.stack([q[order[:, l], l] for l in range(4)], dim=1)
    return legs.reshape(n, 12)


@pytest.mark.parametrize("name", ROBOTS)
def test_round_trip_recovers_joints(name):
    k = get_kinematics(name)
    q = locomotion_poses(name, 500, seed=10)
    q_ik, res = solve_leg_ik(name, k.foot_positions_base(q))
    assert res.shape == (500, 4) and q_ik.shape == (500, 12)
    assert res.max() < 1e-4
    assert (q_ik - q).abs().max() < 1e-6


@pytest.mark.parametrize("name", ROBOTS)
def test_round_trip_whole_joint_range(name):
    """Anywhere in the limits the toe is reached; where two branches reach it
    (toe near the hip plane) ``initial`` selects the wanted one."""
    s, k = get_robot(name), get_kinematics(name)
    g = torch.Generator().manual_seed(11)
    q = s.lower + (s.upper - s.lower) * torch.rand(1000, 12, generator=g, dtype=torch.float64)
    toes = k.foot_positions_base(q)
    q_ik, res = solve_leg_ik(name, toes)
    assert res.max() < 1e-4 and _within(q_ik, s)
    assert ((k.foot_positions_base(q_ik) - toes).norm(dim=-1) - res).abs().max() < 1e-12
    q_ik2, res2 = solve_leg_ik(name, toes, initial=q)
    assert res2.max() < 1e-4 and (q_ik2 - q).abs().max() < 1e-6


def test_spec_argument_batch_shapes_and_float32():
    s, k = get_robot("a1"), get_kinematics("a1")
    q = locomotion_poses("a1", 12, seed=12).reshape(3, 4, 12)
    toes = k.foot_positions_base(q).float()
    q_ik, res = solve_leg_ik(s, toes)
    assert q_ik.shape == (3, 4, 12) and res.shape == (3, 4, 4)
    assert q_ik.dtype == torch.float32 and res.dtype == torch.float32
    assert (q_ik.double() - q).abs().max() < 1e-4
    single, _ = solve_leg_ik("a1", toes[0, 0])
    assert single.shape == (12,)
    with pytest.raises(ValueError):
        solve_leg_ik("a1", torch.zeros(4, 2))


@pytest.mark.parametrize("name", ROBOTS)
def test_unreachable_targets_stay_finite_and_in_limits(name):
    s, k = get_robot(name), get_kinematics(name)
    g = torch.Generator().manual_seed(13)
    hips = k.joint_axes_zero()[0][0::3]
    targets = torch.cat([
        2.0 * torch.randn(500, 4, 3, generator=g, dtype=torch.float64),  # mostly far away
        hips.expand(1, 4, 3),                                            # at the hip joint
        (hips + torch.tensor([0.0, 0.0, -5.0], dtype=torch.float64)).expand(1, 4, 3),
        torch.zeros(1, 4, 3, dtype=torch.float64),                       # trunk origin
    ])
    q, res = solve_leg_ik(name, targets)
    assert torch.isfinite(q).all() and torch.isfinite(res).all() and _within(q, s)
    assert torch.allclose((k.foot_positions_base(q) - targets).norm(dim=-1), res, atol=1e-12)
    # straight below the hip, 5 m down: the leg stretches towards it
    toe = k.foot_positions_base(q[-2])
    reach = (toe - hips).norm(dim=-1)
    max_reach = (k.foot_positions_base(torch.zeros(12, dtype=torch.float64)) - hips).norm(dim=-1)
    calf_straightest = s.upper[2::3].abs().min()
    assert (reach > 0.9 * max_reach * torch.cos(calf_straightest / 2)).all()
    assert (toe[:, 2] < hips[:, 2] - 0.2).all()


def test_refinement_never_hurts_and_helps_when_clamped():
    s, k = get_robot("aliengo"), get_kinematics("aliengo")
    q = s.default_joint_pos.repeat(400, 1)
    q[:, 0::3] = torch.linspace(-2.0, 2.0, 400, dtype=torch.float64)[:, None]  # hips beyond +-1.22
    q[:, 2::3] = torch.linspace(-2.7, -0.7, 400, dtype=torch.float64)[:, None]
    toes = k.foot_positions_base(q)
    _, r0 = solve_leg_ik("aliengo", toes, refine_iters=0)
    _, r1 = solve_leg_ik("aliengo", toes)
    assert (r1 <= r0 + 1e-12).all()
    assert r1.sum() < r0.sum()
