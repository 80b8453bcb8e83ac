import pytest
import torch

from quadgen.rl.discriminator import (
    Discriminator,
    gradient_penalty,
    lsgan_loss,
    style_reward_from_logits,
)
from quadgen.rl.replay_buffer import ReplayBuffer


def test_style_reward_formula():
    d = torch.tensor([1.0, -1.0, 3.0, 0.0, 2.0, -5.0])
    # max(0, 1 - (d - 1)^2 / 4): 1 at d = 1, 0 at d = -1 and d = 3, 0.75 at d = 0 and 2
    torch.testing.assert_close(style_reward_from_logits(d), torch.tensor([1.0, 0.0, 0.0, 0.75, 0.75, 0.0]))


def test_lsgan_loss_values():
    assert lsgan_loss(torch.ones(4), -torch.ones(4)).item() == 0.0
    # expert at -1: (−2)^2 = 4, policy at 1: 4 -> 0.5 (4 + 4) = 4
    assert lsgan_loss(-torch.ones(3), torch.ones(5)).item() == pytest.approx(4.0)
    d_e, d_p = torch.tensor([0.0, 2.0]), torch.tensor([0.0, -3.0])
    assert lsgan_loss(d_e, d_p).item() == pytest.approx(0.5 * ((1 + 1) / 2 + (1 + 4) / 2))


def test_gradient_penalty_of_a_linear_discriminator():
    torch.manual_seed(0)
    lin = torch.nn.Linear(6, 1)
    x = torch.randn(32, 6)
    gp = gradient_penalty(lambda v: lin(v).squeeze(-1), x, weight=10.0)
    assert gp.item() == pytest.approx(10.0 * lin.weight.square().sum().item(), rel=1e-6)
    # differentiable w.r.t. the weights: d(10 ||w||^2)/dw = 20 w
    gp.backward()
    torch.testing.assert_close(lin.weight.grad, 20.0 * lin.weight.detach())


def test_quadratic_discriminator_penalty_depends_on_the_input():
    x = torch.tensor([[1.0, 2.0], [0.0, 3.0]])
    # D(x) = sum x^2 -> grad 2x, ||2x||^2 = 4 ||x||^2 -> mean over rows (20 + 36) / 2 = 28
    assert gradient_penalty(lambda v: v.square().sum(-1), x, weight=1.0).item() == pytest.approx(28.0)


def test_discriminator_loss_with_linear_network():
    torch.manual_seed(1)
    disc = Discriminator(obs_dim=5, hidden=())
    assert isinstance(disc.head, torch.nn.Linear) and len(disc.trunk) == 0
    e, e2, p, p2 = (torch.randn(16, 5) for _ in range(4))
    out = disc.loss(e, e2, p, p2, grad_penalty_weight=10.0)
    w = disc.head.weight.detach()
    assert out.grad_penalty.item() == pytest.approx(10.0 * w.square().sum().item(), rel=1e-5)
    d_e, d_p = disc(e, e2).detach(), disc(p, p2).detach()
    assert out.lsgan.item() == pytest.approx(lsgan_loss(d_e, d_p).item(), rel=1e-6)
    assert out.total.item() == pytest.approx(out.lsgan.item() + out.grad_penalty.item(), rel=1e-6)
    assert out.expert_d.item() == pytest.approx(d_e.mean().item(), rel=1e-6)
    reward = disc.style_reward(p, p2)
    assert not reward.requires_grad
    torch.testing.assert_close(reward, style_reward_from_logits(d_p))


def test_normaliser_updates_only_in_training_and_is_used():
    disc = Discriminator(obs_dim=3, hidden=(8,))
    data = torch.tensor([[1.0, 10.0, -4.0], [3.0, 30.0, -2.0]])
    disc.eval()
    disc.update_normalizer(data)
    assert int(disc.normalizer.count) == 0
    disc.train()
    disc.update_normalizer(data)
    torch.testing.assert_close(disc.normalizer.mean, torch.tensor([2.0, 20.0, -3.0]))
    x = disc.normalized_input(data, data)
    eps = disc.normalizer.eps
    torch.testing.assert_close(x[:, :3], (data - data.mean(0)) / (torch.tensor([1.0, 10.0, 1.0]) + eps))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        disc(torch.zeros(2, 4), torch.zeros(2, 4))


def test_training_separates_expert_from_policy():
    torch.manual_seed(0)
    disc = Discriminator(obs_dim=4, hidden=(32, 32))
    opt = torch.optim.Adam(disc.parameters(), lr=3e-3)
    for _ in range(150):
        e = torch.randn(64, 4) + 2.0
        p = torch.randn(64, 4) - 2.0
        out = disc.loss(e, e, p, p)
        opt.zero_grad()
        out.total.backward()
        opt.step()
        disc.update_normalizer(e, p)
    e = torch.randn(256, 4) + 2.0
    p = torch.randn(256, 4) - 2.0
    assert disc.style_reward(e, e).mean() > 0.75 > 0.25 > disc.style_reward(p, p).mean()


def test_replay_buffer_wraps_around():
    buf = ReplayBuffer(obs_dim=2, capacity=5)
    with pytest.raises(RuntimeError, match="empty"):
        buf.sample(1)
    rows = torch.arange(14, dtype=torch.float32).unsqueeze(-1).repeat(1, 2)
    buf.insert(rows[:3], rows[:3] + 100)
    assert len(buf) == 3
    assert torch.equal(buf.states[:3], rows[:3])
    buf.insert(rows[3:7], rows[3:7] + 100)  # 7 rows into 5: rows 5 and 6 overwrite 0 and 1
    assert len(buf) == 5
    assert buf.states[:, 0].tolist() == [5, 6, 2, 3, 4]
    assert torch.equal(buf.next_states, buf.states + 100)
    buf.insert(rows[7:14], rows[7:14] + 100)  # more than the capacity at once: the newest 5 survive
    assert sorted(buf.states[:, 0].tolist()) == [9, 10, 11, 12, 13]
    assert buf.total_inserted == 14
    s, s_next = buf.sample(200, generator=torch.Generator().manual_seed(0))
    assert set(s[:, 0].tolist()) == {9.0, 10.0, 11.0, 12.0, 13.0}
    assert torch.equal(s_next, s + 100)
    # after the big insert the ring continues where it left off: the next row replaces the oldest (9)
    buf.insert(rows[:1], rows[:1] + 100)
    assert sorted(buf.states[:, 0].tolist()) == [0, 10, 11, 12, 13]
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        buf.insert(torch.zeros(3, 3), torch.zeros(3, 3))


def test_loss_reuses_the_expert_forward_for_the_same_gradient_penalty():
    torch.manual_seed(0)
    disc = Discriminator(4, hidden=(16, 16))
    e, e2, p, p2 = (torch.randn(32, 4) for _ in range(4))
    out = disc.loss(e, e2, p, p2, grad_penalty_weight=10.0)
    reference = gradient_penalty(disc.logits_of_input, disc.normalized_input(e, e2), 10.0)
    torch.testing.assert_close(out.grad_penalty, reference)
    assert out.grad_penalty.requires_grad and float(out.grad_penalty) > 0
