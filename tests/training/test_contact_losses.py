"""The contact, stance and joint-limit terms (issue 23) on small inputs whose answer is known."""

import math

import pytest
import torch

from quadgen.models.cmoe import CMoEDecoder
from quadgen.training import losses as L
from quadgen.training.config import ContactLossConfig, GeneratorConfig

DT = 1.0 / 30.0


def _feet(xy_per_frame: list[list[tuple[float, float]]], z: float = 0.0) -> torch.Tensor:
    """(1, T, F, 3) toe positions from per-frame (x, y) of each foot at height z."""
    return torch.tensor([[[x, y, z] for x, y in frame] for frame in xy_per_frame], dtype=torch.float64).unsqueeze(0)


def test_a_still_stance_foot_costs_nothing_and_a_sliding_one_its_speed():
    T = 5
    still = _feet([[(0.0, 0.0)] for _ in range(T)])
    slide = _feet([[(0.1 * t, 0.0)] for t in range(T)])  # 0.1 m a frame: 3 m/s
    contact = torch.ones(1, T, 1, dtype=torch.float64)
    assert float(L.stance_velocity(still, contact, DT)) == pytest.approx(0.0, abs=1e-5)
    assert float(L.stance_velocity(slide, contact, DT)) == pytest.approx(3.0, rel=1e-6)
    # a swing foot (not in contact) may move freely; one step of contact out of four counts a quarter
    assert float(L.stance_velocity(slide, torch.zeros_like(contact), DT)) == 0.0
    half = torch.tensor([[[1.0], [1.0], [0.0], [0.0], [0.0]]], dtype=torch.float64)
    assert float(L.stance_velocity(slide, half, DT)) == pytest.approx(3.0 / 4, rel=1e-6)


def test_contact_labels_need_a_low_and_slow_toe():
    T = 4
    feet = torch.cat([_feet([[(0.0, 0.0)] for _ in range(T)]),  # low, still
                      _feet([[(0.1 * t, 0.0)] for t in range(T)]),  # low, 3 m/s
                      _feet([[(0.0, 0.0)] for _ in range(T)], z=0.2)], dim=2)  # high, still
    height = feet[..., 2]
    labels = L.contact_labels(feet, height, height_threshold=0.03, speed_threshold=0.3, dt=DT)
    assert labels.shape == (1, T, 3)
    assert labels[0, :, 0].tolist() == [1.0] * T
    assert labels[0, :, 1].tolist() == [0.0] * T
    assert labels[0, :, 2].tolist() == [0.0] * T


def test_contact_consistency_charges_a_predicted_contact_for_motion_and_height():
    T = 3
    low_still = _feet([[(0.0, 0.0)] for _ in range(T)])
    low_slide = _feet([[(0.1 * t, 0.0)] for t in range(T)])
    lifted = _feet([[(0.0, 0.0)] for _ in range(T)], z=0.13)
    sure = torch.ones(1, T - 1, 1, dtype=torch.float64)
    thr = 0.03
    assert float(L.contact_consistency(sure, low_still, low_still[..., 2], thr, DT)) == pytest.approx(0.0, abs=1e-5)
    assert float(L.contact_consistency(sure, low_slide, low_slide[..., 2], thr, DT)) == pytest.approx(3.0, rel=1e-6)
    assert float(L.contact_consistency(sure, lifted, lifted[..., 2], thr, DT)) == pytest.approx(0.1 / DT, rel=1e-5)
    # predicting no contact is free whatever the toe does
    assert float(L.contact_consistency(torch.zeros_like(sure), low_slide, low_slide[..., 2], thr, DT)) == 0.0


def test_contact_bce_is_zero_for_confident_right_answers_and_log2_at_even_odds():
    labels = torch.tensor([[1.0, 0.0, 1.0, 0.0]])
    assert float(L.contact_bce(torch.tensor([[20.0, -20.0, 20.0, -20.0]]), labels)) < 1e-8
    assert float(L.contact_bce(torch.zeros(1, 4), labels)) == pytest.approx(math.log(2.0))


def test_joint_limit_margin_and_power():
    lower, upper = torch.tensor([-1.0, -1.0]), torch.tensor([1.0, 1.0])
    inside = torch.tensor([[0.5, -0.5]])
    at_limit = torch.tensor([[1.0, 0.0]], requires_grad=True)
    assert float(L.joint_limit(inside, lower, upper, margin=0.02, power=1)) == 0.0
    # the paper's term: zero at the limit, and so is its gradient (nothing pushes the output back inside)
    loss2 = L.joint_limit(at_limit, lower, upper)
    loss2.backward()
    assert float(loss2.detach()) == 0.0 and float(at_limit.grad.abs().sum()) == 0.0
    at_limit.grad = None
    loss1 = L.joint_limit(at_limit, lower, upper, margin=0.02, power=1)
    loss1.backward()
    assert float(loss1.detach()) == pytest.approx(0.02)
    assert at_limit.grad.tolist() == [[1.0, 0.0]]  # a constant push inwards on the joint at its limit
    beyond = torch.tensor([[-1.1, 0.0]])
    assert float(L.joint_limit(beyond, lower, upper)) == pytest.approx(0.01)
    assert float(L.joint_limit(beyond, lower, upper, margin=0.02, power=1)) == pytest.approx(0.12)


def test_contact_head_is_an_extra_output_that_leaves_the_other_weights_alone():
    kw = dict(latent_dim=4, num_experts=2, encoder_hidden=(16,), gate_hidden=(8,), expert_hidden=(16,))
    torch.manual_seed(0)
    plain = CMoEDecoder(**kw)
    torch.manual_seed(0)
    headed = CMoEDecoder(**kw, contact_head=True)
    for (name, a), (_n, b) in zip(plain.state_dict().items(), ((k, v) for k, v in headed.state_dict().items()
                                                               if not k.startswith("contact."))):
        assert torch.equal(a, b), name
    B, D = 3, plain.cfg.state_dim
    s = torch.zeros(B, D)
    s[:, 3] = 1.0
    s[:, 7] = 1.0  # identity 6D
    out_plain = plain(s, s, torch.zeros(B, 3), torch.zeros(B, plain.cfg.phase_dim))
    out_headed = headed(s, s, torch.zeros(B, 3), torch.zeros(B, plain.cfg.phase_dim))
    assert out_plain.contact is None and out_headed.contact.shape == (B, 4)
    assert torch.equal(out_plain.state, out_headed.state)


def test_contact_settings_are_validated():
    for bad in ({"speed_threshold": 0.0}, {"joint_limit_margin": -0.1}, {"joint_limit_power": 3}):
        with pytest.raises(ValueError, match="contacts\\."):
            ContactLossConfig(**bad)
    with pytest.raises(ValueError, match="contact_head"):
        GeneratorConfig(cmoe_loss_weights={"contact": 1.0})
    with pytest.raises(ValueError, match="unknown loss term"):
        GeneratorConfig(sampler_loss_weights={"stanze": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        GeneratorConfig(sampler_loss_weights={"stance": -1.0})
