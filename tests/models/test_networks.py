"""Shapes, invariants and paper-table checks of the motion generator networks."""

import math

import pytest
import torch
from torch import nn

from quadgen.models.cmoe import CMoE
from quadgen.models.pae import PAE
from quadgen.models.phase_predictor import PhasePredictor
from quadgen.models.registry import build_model, checkpoint, from_checkpoint, model_config
from quadgen.models.sampler import Sampler
from quadgen.models import state as st
from quadgen.models.cmoe import BlendedLinear
from quadgen.models.pae import fft_parameters
from quadgen.utils import rotations as rot

TINY = {
    "PAE": dict(input_channels=12, phase_channels=3, window=15, fps=15.0),
    "CMoE": dict(phase_dim=6, latent_dim=4, num_experts=3, encoder_hidden=[16], gate_hidden=[8], expert_hidden=[16, 16]),
    "Sampler": dict(phase_channels=3, latent_dim=4, encoder_hidden=16, embedding_dim=8, lstm_hidden=16,
                    decoder_hidden=[16], style_dim=4),
    "PhasePredictor": dict(phase_channels=3, sequence_length=6, channels=8),
}


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    # The test machines are small and shared; one thread is faster for tiny nets.
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def random_states(*lead, yaw_only=False):
    q = rot.normalize(torch.randn(*lead, 4))
    if yaw_only:
        q = rot.yaw_quaternion(torch.rand(*lead) * 2 * math.pi)
    return st.pack_state(torch.randn(*lead, 3), q, torch.randn(*lead, 12))


def n_params(m):
    return sum(p.numel() for p in m.parameters())


# ----------------------------------------------------------------------------- state
def test_pack_unpack_roundtrip():
    pos, q, j = torch.randn(5, 3), rot.canonical(rot.normalize(torch.randn(5, 4))), torch.randn(5, 12)
    s = st.pack_state(pos, q, j)
    assert s.shape == (5, st.STATE_DIM)
    p2, q2, j2 = st.unpack_state(s)
    torch.testing.assert_close(p2, pos)
    torch.testing.assert_close(q2, q, atol=1e-5, rtol=0)
    torch.testing.assert_close(j2, j)


def test_relative_roundtrip_and_heading_invariance():
    s, f = random_states(7), random_states(7)
    rel = st.relative_state(s, f)
    torch.testing.assert_close(st.from_relative(rel, f), s, atol=1e-5, rtol=0)
    # the current state in its own frame has zero planar position and keeps its height
    own = st.relative_state(f, f)
    torch.testing.assert_close(own[:, :2], torch.zeros(7, 2), atol=1e-6, rtol=0)
    torch.testing.assert_close(own[:, 2], f[:, 2])
    # delta / apply_delta invert each other
    torch.testing.assert_close(st.apply_delta(f, st.state_delta(f, s)), s, atol=1e-4, rtol=0)
    # rigidly moving both states in the plane leaves the delta unchanged
    yaw = torch.rand(7) * 6.0
    shift = torch.randn(7, 3) * torch.tensor([1.0, 1.0, 0.0])
    move = st.pack_state(shift, rot.yaw_quaternion(yaw), torch.zeros(7, 12))
    f2, s2 = st.from_relative(f, move), st.from_relative(s, move)
    torch.testing.assert_close(st.state_delta(f2, s2), st.state_delta(f, s), atol=1e-4, rtol=0)


def test_root_velocity_forward_motion():
    yaw = torch.tensor([0.5])
    s0 = st.pack_state(torch.zeros(1, 3), rot.yaw_quaternion(yaw), torch.zeros(1, 12))
    step = torch.stack([torch.cos(yaw), torch.sin(yaw), torch.zeros(1)], -1) * 0.1
    s1 = st.pack_state(step, rot.yaw_quaternion(yaw + 0.03), torch.zeros(1, 12))
    v = st.root_velocity(s0, s1, dt=0.1)
    torch.testing.assert_close(v, torch.tensor([[1.0, 0.0, 0.3]]), atol=1e-5, rtol=0)


def test_normalizer_stats_in_state_dict():
    norm = st.StateNormalizer(3).fit(torch.tensor([[1.0, 2.0, 5.0], [3.0, 2.0, 7.0]]))
    torch.testing.assert_close(norm.mean, torch.tensor([2.0, 2.0, 6.0]))
    torch.testing.assert_close(norm.std, torch.tensor([1.0, 1.0, 1.0]))  # constant feature keeps std 1
    other = st.StateNormalizer(3)
    other.load_state_dict(norm.state_dict())
    assert bool(other.fitted)
    x = torch.randn(4, 3)
    torch.testing.assert_close(other.denormalize(other(x)), x)


# ----------------------------------------------------------------------------- PAE
def test_fft_parameters_exact_on_sine():
    n, fps = 61, 30.0
    t = (torch.arange(n, dtype=torch.float64) - (n - 1) / 2) / fps
    freqs = torch.fft.rfftfreq(n, d=1 / fps, dtype=torch.float64)[1:]
    k = 4  # an exact FFT bin: f = k fps / n
    f = k * fps / n
    curve = 0.7 * torch.sin(2 * math.pi * (f * t + 0.1)) + 0.3
    F, A, B = fft_parameters(curve, freqs)
    assert abs(F.item() - f) < 1e-9
    assert abs(A.item() - 0.7) < 1e-9
    assert abs(B.item() - 0.3) < 1e-9


def test_pae_shapes_and_manifold():
    pae = PAE(**TINY["PAE"])
    x = torch.randn(2, 12, 15)
    out = pae(x)
    assert out.reconstruction.shape == x.shape and out.target.shape == x.shape
    assert out.latent.shape == (2, 3, 15) and out.signal.shape == (2, 3, 15)
    assert all(p.shape == (2, 3) for p in out.params)
    pae.eval()
    m = pae.phase_manifold(x)
    assert m.phase.shape == (2, 6)
    torch.testing.assert_close(m.phase[:, :3] ** 2 + m.phase[:, 3:] ** 2, m.amplitude**2)
    seq = pae.sequence_manifold(torch.randn(2, 40, 12), batch_size=17)
    assert seq.phase.shape == (2, 40, 6) and seq.frequency.shape == (2, 40, 3)
    # the manifold of frame t equals that of the window centred on t
    jv = torch.randn(1, 40, 12)
    seq = pae.sequence_manifold(jv)
    win = jv[:, 10:25].transpose(1, 2)  # centred on frame 17
    torch.testing.assert_close(seq.phase[:, 17], pae.phase_manifold(win).phase, atol=1e-5, rtol=0)


# ----------------------------------------------------------------------------- CMoE
def test_cmoe_shapes_gate_and_decode():
    torch.manual_seed(0)
    cm = CMoE(**TINY["CMoE"], zero_init_output=False)
    s0, s1 = random_states(2), random_states(2)
    v = st.root_velocity(s0, s1, 1 / 30)
    cm.fit_normalizers(random_states(50), random_states(50), torch.randn(50, 3))
    ph = torch.randn(2, 6)
    out = cm(s0, s1, v, ph)
    assert out.state.shape == (2, 21) and out.mu.shape == (2, 4) and out.gate.shape == (2, 3)
    torch.testing.assert_close(out.gate.sum(-1), torch.ones(2))
    assert (out.gate > 0).all()
    # 6D part of the prediction is a valid rotation
    R = st.root_matrix(out.state)
    torch.testing.assert_close(out.state[:, 3:9], rot.matrix_to_6d(R), atol=1e-5, rtol=0)
    cm.eval()
    out = cm(s0, s1, v, ph)
    torch.testing.assert_close(out.z, out.mu)
    torch.testing.assert_close(cm.decode(s0, v, ph, out.mu), out.state)


def test_blended_weights_equal_manual_blend():
    torch.manual_seed(0)
    layer = BlendedLinear(5, 4, 3)
    gate = torch.softmax(torch.randn(2, 3), -1)
    x = torch.randn(2, 5)
    w, b = layer.blended_weights(gate)
    for i in range(2):
        w_manual = sum(gate[i, k] * layer.weight[k] for k in range(3))
        b_manual = sum(gate[i, k] * layer.bias[k] for k in range(3))
        torch.testing.assert_close(w[i], w_manual)
        torch.testing.assert_close(b[i], b_manual)
        torch.testing.assert_close(layer(x, gate)[i], x[i] @ w_manual + b_manual)
        torch.testing.assert_close(layer.forward_blended(x, gate)[i], x[i] @ w_manual + b_manual)


# ----------------------------------------------------------------------------- sampler
def test_sampler_rollout_shapes_determinism_and_grad():
    torch.manual_seed(0)
    cm = CMoE(**TINY["CMoE"], zero_init_output=False).eval()
    for p in cm.parameters():
        p.requires_grad_(False)
    sa = Sampler(**TINY["Sampler"])
    s0, sT = random_states(2), random_states(2)
    ph = torch.randn(2, 6)
    sa.eval()
    r1 = sa.rollout(cm, s0, ph, sT, n_frames=5, style="gallop")
    r2 = sa.rollout(cm, s0, ph, sT, n_frames=5, style="gallop")
    assert r1.states.shape == (2, 5, 21) and r1.phases.shape == (2, 5, 6)
    assert r1.latents.shape == (2, 5, 4) and r1.velocities.shape == (2, 5, 3)
    assert r1.amplitudes.shape == (2, 5, 3) and r1.frequencies.shape == (2, 5, 3)
    torch.testing.assert_close(r1.states, r2.states, rtol=0, atol=0)
    other = sa.rollout(cm, s0, ph, sT, n_frames=5, style=["pacing", 1])
    assert not torch.allclose(other.states, r1.states)
    # context frames warm the LSTM
    ctx = sa.rollout(cm, random_states(2, 3), torch.randn(2, 3, 6), sT, n_frames=4, style=None)
    assert ctx.states.shape == (2, 4, 21)
    # training mode: target noise makes it stochastic, gradients reach the sampler only
    sa.train()
    r3 = sa.rollout(cm, s0, ph, sT, n_frames=40)
    r4 = sa.rollout(cm, s0, ph, sT, n_frames=40)
    assert not torch.allclose(r3.states, r4.states)
    r3.states.square().mean().backward()
    assert sa.lstm.weight_ih.grad is not None and sa.lstm.weight_ih.grad.abs().sum() > 0
    assert all(p.grad is None for p in cm.parameters())


def test_phase_advance_without_prediction_rotates_by_2pi_f_dt():
    sa = Sampler(**TINY["Sampler"], phase_blend=1.0, dt=0.1)
    amp = torch.tensor([[1.0, 2.0, 0.5]])
    p0 = torch.cat([amp, torch.zeros(1, 3)], -1)  # angle 0
    freq = torch.tensor([[1.0, 0.5, 2.0]])
    p1 = sa.advance_phase(p0, torch.zeros(1, 6), amp, freq)
    ang = 2 * math.pi * freq * 0.1
    torch.testing.assert_close(p1, torch.cat([amp * torch.cos(ang), amp * torch.sin(ang)], -1))


# ----------------------------------------------------------------------------- phase predictor
def test_phase_predictor_matches_paper_table():
    pp = PhasePredictor()  # paper size
    convs = [m for m in pp.modules() if isinstance(m, nn.Conv1d)]
    assert [c.kernel_size[0] for c in convs] == [5, 3, 3]
    assert [c.padding[0] for c in convs] == [2, 1, 1]
    assert [c.out_channels for c in convs] == [1024, 1024, 1024]
    assert [len(b) for b in pp.features] == [4, 4, 3]
    for block in pp.features:
        assert isinstance(block[0], nn.Conv1d) and isinstance(block[1], nn.BatchNorm1d)
        assert isinstance(block[2], nn.ReLU)
    drops = [m for m in pp.modules() if isinstance(m, nn.Dropout)]
    assert [d.p for d in drops] == [0.4, 0.4]
    assert pp.head.in_features == 1024 and pp.head.out_features == 5 * 3
    pp.eval()
    out = pp(torch.randn(2, 21))
    assert out.phase.shape == (2, 10) and out.frequency.shape == (2, 5) and out.raw.shape == (2, 15)


def test_phase_predictor_tiny():
    pp = PhasePredictor(**TINY["PhasePredictor"])
    out = pp(pp.frame_features(random_states(2)))
    assert out.raw.shape == (2, 9)


# ----------------------------------------------------------------------------- paper sizes, registry
def test_paper_size_networks_forward_batch2():
    torch.manual_seed(0)
    pae, cm, sa, pp = PAE(), CMoE(), Sampler(), PhasePredictor()
    assert pae.encoder[0].out_channels == 4 and pae.encoder[0].kernel_size[0] == 61
    assert pae(torch.randn(2, 12, 61)).reconstruction.shape == (2, 12, 61)
    s0, s1 = random_states(2), random_states(2)
    out = cm(s0, s1, torch.randn(2, 3), torch.randn(2, 10))
    assert out.state.shape == (2, 21) and out.gate.shape == (2, 8) and out.z.shape == (2, 32)
    assert cm.experts.layers[0].weight.shape == (8, 21 + 3 + 32, 512)
    assert cm.experts.layers[1].weight.shape == (8, 512 + 32, 512)
    assert sa.lstm.hidden_size == 1024
    r = sa.eval().rollout(cm.eval(), s0, torch.randn(2, 10), s1, n_frames=2, style="trotting")
    assert r.states.shape == (2, 2, 21)
    assert pp.eval()(torch.randn(2, 21)).raw.shape == (2, 15)
    # the phase predictor's size from the paper's table (Conv1d k5 / k3 / k3 with
    # 1024 channels, each with BatchNorm, then Linear 1024 -> PhaseDim x 3): an
    # extra or missing layer changes this count
    c_in, c = pp.features[0][0].in_channels, 1024
    paper = (c_in * c * 5 + c) + 2 * c + 2 * (c * c * 3 + c + 2 * c) + (c * 15 + 15)
    assert n_params(pp) == paper


@pytest.mark.parametrize("name", sorted(TINY))
def test_registry_build_and_checkpoint_roundtrip(name):
    model = build_model({"class_name": name, **TINY[name]})
    assert model_config(model)["class_name"] == name
    norm = next(m for m in model.modules() if isinstance(m, st.StateNormalizer))
    norm.fit(torch.randn(10, norm.dim) * 3 + 1)
    again = from_checkpoint(checkpoint(model))
    for (k, a), (_, b) in zip(model.state_dict().items(), again.state_dict().items()):
        torch.testing.assert_close(a, b, msg=k)


def test_registry_rejects_unknown_keys():
    with pytest.raises(KeyError, match="class_name"):
        build_model({"phase_channels": 5})
    with pytest.raises(KeyError, match="Nope"):
        build_model({"class_name": "Nope"})
    with pytest.raises(KeyError, match="phase_chanels"):
        build_model({"class_name": "PAE", "phase_chanels": 5})
