"""Loss terms of quadgen.training.losses."""

import math
from types import SimpleNamespace

import pytest
import torch

from quadgen.models import state as st
from quadgen.training import losses as L
from quadgen.utils import rotations as rot


class ToyKinematics:
    """Floating base with 5 links whose root-frame positions depend linearly on the joints."""

    def __init__(self):
        g = torch.Generator().manual_seed(1)
        self.offsets = torch.randn(5, 3, generator=g, dtype=torch.float64)
        self.mix = torch.randn(5, 3, 12, generator=g, dtype=torch.float64) * 0.1

    def forward(self, root_pos, root_quat, joint_pos):
        dt = joint_pos.dtype
        local = self.offsets.to(dt) + torch.einsum("lcj,...j->...lc", self.mix.to(dt), joint_pos)
        q = root_quat.unsqueeze(-2).expand(local.shape[:-1] + (4,))
        world = rot.rotate(q, local) + root_pos.unsqueeze(-2)
        return SimpleNamespace(link_pos=world, foot_pos=world[..., :4, :])


def states(*lead):
    return st.pack_state(torch.randn(*lead, 3), rot.normalize(torch.randn(*lead, 4)), torch.randn(*lead, 12))


def test_zero_on_identical_inputs():
    s = states(3, 4)
    kin = ToyKinematics()
    assert L.fk_position(s, s.clone(), kin).item() == pytest.approx(0.0, abs=1e-10)
    for v in L.state_terms(s, s.clone()).values():
        assert v.item() == 0.0
    a = torch.randn(3, 4, 10)
    for fn in (L.phase, L.amplitude, L.frequency, L.last_frame, L.mean_abs_norm, L.pae_reconstruction):
        assert fn(a, a.clone()).item() == 0.0


def test_kl_zero_at_standard_normal_and_formula():
    assert L.kl(torch.zeros(4, 32), torch.zeros(4, 32)).item() == 0.0
    mu = torch.tensor([[1.0, 0.0]])
    logvar = torch.tensor([[0.0, math.log(2.0)]])
    expected = 0.5 * ((1 + 1 - 1 - 0) + (2 + 0 - 1 - math.log(2.0)))
    assert L.kl(mu, logvar).item() == pytest.approx(expected, rel=1e-6)


def test_joint_limit():
    lower, upper = -torch.ones(12), torch.ones(12)
    inside = torch.rand(2, 12) * 1.8 - 0.9
    assert L.joint_limit(inside, lower, upper).item() == 0.0
    at = torch.stack([lower, upper])
    assert L.joint_limit(at, lower, upper).item() == 0.0
    q = torch.zeros(1, 12)
    q[0, 0], q[0, 5] = 1.5, -1.2
    assert L.joint_limit(q, lower, upper).item() == pytest.approx(0.5**2 + 0.2**2, rel=1e-5)
    assert L.joint_limit(q, lower.tolist(), upper.tolist()).item() > 0


def test_fk_position_root_translation_gives_d_squared():
    kin = ToyKinematics()
    gt = states(2, 3).double()
    d = torch.tensor([0.3, -0.4, 1.2], dtype=torch.float64)
    pred = gt.clone()
    pred[..., :3] += d
    assert L.fk_position(pred, gt, kin).item() == pytest.approx((d**2).sum().item(), rel=1e-9)
    last = L.last_frame_position(pred, gt, kin)
    assert last.item() == pytest.approx((d**2).sum().item(), rel=1e-9)


def test_state_positions_match_direct_fk_toy():
    kin = ToyKinematics()
    s = states(4).double()
    links, feet = st.state_positions(s, kin)
    p, q, j = st.unpack_state(s)
    direct = kin.forward(p, q, j)
    torch.testing.assert_close(links, direct.link_pos)
    torch.testing.assert_close(feet, direct.foot_pos)


def test_foot_skating():
    dt = 0.1
    T = 5
    planted = torch.zeros(1, T, 4, 3)
    h_low = torch.zeros(1, T, 4)
    assert L.foot_skating(planted, h_low, 0.02, dt).item() == pytest.approx(0.0, abs=1e-5)
    speed = 0.7
    t = torch.arange(T, dtype=torch.float32) * dt
    sliding = torch.zeros(1, T, 4, 3)
    sliding[..., 0] = (speed * t).view(1, T, 1)
    assert L.foot_skating(sliding, h_low, 0.02, dt).item() == pytest.approx(speed, rel=1e-4)
    assert L.foot_skating(sliding, h_low, 0.02, dt, squared=True).item() == pytest.approx(speed**2, rel=1e-4)
    high = torch.full((1, T, 4), 0.1)
    assert L.foot_skating(sliding, high, 0.02, dt).item() == 0.0
    # vertical motion does not count as skating
    lifting = torch.zeros(1, T, 4, 3)
    lifting[..., 2] = t.view(1, T, 1) * 0.01
    assert L.foot_skating(lifting, h_low, 0.02, dt).item() == pytest.approx(0.0, abs=1e-5)


def test_state_terms_values():
    gt = states(2)
    pred = gt.clone()
    pred[:, 9:] += 0.1  # all 12 joints off by 0.1
    terms = L.state_terms(pred, gt)
    assert terms["rot"].item() == pytest.approx(12 * 0.01, rel=1e-5)
    assert terms["ori"].item() == 0.0 and terms["root_pos"].item() == 0.0


def test_total_loss_weights_and_logging():
    a = torch.tensor(2.0, requires_grad=True)
    terms = {"kl": a * 1.0, "rot": a * 3.0, "foot": a * 0.5}
    total, log = L.total_loss(terms, {"kl": 0.001, "rot": 1.0, "foot": 0.0, "unused": 5.0})
    assert total.item() == pytest.approx(0.002 + 6.0)
    assert log == pytest.approx({"kl": 2.0, "rot": 6.0, "foot": 1.0, "total": 6.002})
    assert all(isinstance(v, float) for v in log.values())
    total.backward()
    assert a.grad.item() == pytest.approx(0.001 + 3.0)
    with pytest.raises(KeyError, match="foot"):
        L.total_loss(terms, {"kl": 1.0, "rot": 1.0})
    total, _ = L.total_loss(terms, {}, default_weight=1.0)
    assert total.item() == pytest.approx(9.0)


def _real_robot():
    from quadgen.robots.spec import get_kinematics, get_robot

    return get_kinematics("aliengo"), get_robot("aliengo")


def test_real_fk_translation_and_root_decomposition():
    kin, spec = _real_robot()
    torch.manual_seed(0)
    lower = torch.as_tensor(spec.lower, dtype=torch.float64)
    upper = torch.as_tensor(spec.upper, dtype=torch.float64)
    lo, hi = lower.clamp(min=-2.0), upper.clamp(max=2.0)
    q = lo + (hi - lo) * torch.rand(3, 12, dtype=torch.float64)
    quat = rot.normalize(torch.randn(3, 4, dtype=torch.float64))
    gt = st.pack_state(torch.randn(3, 3, dtype=torch.float64), quat, q)
    # the root-frame decomposition used by the losses equals the kinematics' own root handling
    links, feet = st.state_positions(gt, kin)
    direct = kin.forward(gt[:, :3], quat, q)
    torch.testing.assert_close(links, direct.link_pos, atol=1e-9, rtol=0)
    torch.testing.assert_close(feet, direct.foot_pos, atol=1e-9, rtol=0)
    d = torch.tensor([0.1, 0.2, -0.05], dtype=torch.float64)
    pred = gt.clone()
    pred[:, :3] += d
    assert L.fk_position(pred, gt, kin).item() == pytest.approx((d**2).sum().item(), rel=1e-9)
    assert L.joint_limit(q, lower, upper).item() == 0.0
    # float32 states work too
    assert torch.isfinite(L.fk_position(pred.float(), gt.float(), kin))
