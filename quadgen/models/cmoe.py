"""CMoE decoder: a conditional VAE whose decoder is a phase-gated mixture of experts.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Sec. "CMoEs Decoder"; network layout of RSMT's manifold CVAE
(Song et al. 2023) with MANN-style blended expert weights (Zhang et al. 2018).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from quadgen.models import state as st
from quadgen.models.state import StateNormalizer
from quadgen.utils.mapping import config_with_overrides
from quadgen.vocabulary import FOOT_NAMES
from quadgen.models.config import (  # noqa: F401 (moved to quadgen.models.config; importable from here too)
    CMoEConfig,
)

#: toes of a quadruped, in the canonical foot order (:data:`quadgen.vocabulary.FOOT_NAMES`)
NUM_FEET = len(FOOT_NAMES)

_ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int | None, activation=nn.ELU,
        activate_output: bool = False) -> nn.Sequential:
    """Linear-activation stack; ``out_dim=None`` ends on the last hidden layer."""
    if isinstance(activation, str):
        activation = _ACTIVATIONS[activation]
    layers: list[nn.Module] = []
    dim = in_dim
    for h in hidden:
        layers += [nn.Linear(dim, h), activation()]
        dim = h
    if out_dim is not None:
        layers.append(nn.Linear(dim, out_dim))
        if activate_output:
            layers.append(activation())
    return nn.Sequential(*layers)


class BlendedLinear(nn.Module):
    """Linear layer whose weights are a gate-weighted blend of K expert weights.

    Paper: In-between Motion Generation Based Multi-Style Quadruped Robot
    Locomotion (expert pool of the CMoEs decoder), MANN/RSMT style:
    ``W(g) = sum_k g_k W_k``, ``b(g) = sum_k g_k b_k``, ``y = x W(g) + b(g)``,
    per sample and batched (einsum / baddbmm in :meth:`forward_blended`; the
    default :meth:`forward` evaluates the same sum without building W(g)).
    """

    def __init__(self, in_features: int, out_features: int, num_experts: int) -> None:
        super().__init__()
        self.in_features, self.out_features, self.num_experts = in_features, out_features, num_experts
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default init, per expert
        self.weight = nn.Parameter(torch.empty(num_experts, in_features, out_features).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(num_experts, out_features).uniform_(-bound, bound))

    def blended_weights(self, gate: Tensor) -> tuple[Tensor, Tensor]:
        """gate (B, K) -> weight (B, in, out), bias (B, out)."""
        return torch.einsum("bk,kio->bio", gate, self.weight), gate @ self.bias

    def forward_blended(self, x: Tensor, gate: Tensor) -> Tensor:
        """Reference path: materialise W(g) per sample (B x in x out) and bmm."""
        lead = x.shape[:-1]
        x2 = x.reshape(-1, self.in_features)
        w, b = self.blended_weights(gate.reshape(-1, self.num_experts))
        y = torch.baddbmm(b.unsqueeze(1), x2.unsqueeze(1), w).squeeze(1)
        return y.reshape(lead + (self.out_features,))

    def forward(self, x: Tensor, gate: Tensor) -> Tensor:
        """``x W(g) + b(g)`` computed as ``sum_k g_k (x W_k + b_k)``.

        Algebraically identical to :meth:`forward_blended` (linearity) but it
        never materialises one weight matrix per sample, which is ~5x faster
        on a CPU at paper size.
        """
        lead = x.shape[:-1]
        x2 = x.reshape(-1, self.in_features)
        g = gate.reshape(-1, self.num_experts)
        per_expert = torch.einsum("bi,kio->bko", x2, self.weight) + self.bias  # (B, K, out)
        y = torch.einsum("bk,bko->bo", g, per_expert)
        return y.reshape(lead + (self.out_features,))

    def extra_repr(self) -> str:
        return f"in={self.in_features}, out={self.out_features}, experts={self.num_experts}"


class ExpertPool(nn.Module):
    """Stack of :class:`BlendedLinear` layers (ELU), the latent z concatenated
    to the input of every layer after the first (MVAE/RSMT style).

    Paper: In-between Motion Generation Based Multi-Style Quadruped Robot
    Locomotion (expert pool predicting delta s^{t+1}).
    """

    def __init__(self, in_dim: int, hidden: Sequence[int], out_dim: int, latent_dim: int,
                 num_experts: int, latent_every_layer: bool = True) -> None:
        super().__init__()
        self.latent_every_layer = latent_every_layer
        dims = [in_dim, *hidden, out_dim]
        extra = latent_dim if latent_every_layer else 0
        self.layers = nn.ModuleList(
            BlendedLinear(dims[i] + (extra if i > 0 else 0), dims[i + 1], num_experts) for i in range(len(dims) - 1)
        )

    def forward(self, x: Tensor, z: Tensor, gate: Tensor) -> Tensor:
        h = x
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            if i > 0 and self.latent_every_layer:
                h = torch.cat([h, z], dim=-1)
            h = layer(h, gate)
            if i < last:
                h = F.elu(h)
        return h


class CMoEOutput(NamedTuple):
    state: Tensor  # predicted s^{t+1} (..., D), world frame
    delta: Tensor  # predicted heading-frame delta (..., D), physical units
    mu: Tensor
    logvar: Tensor
    z: Tensor
    gate: Tensor  # (..., K)
    contact: Tensor | None = None  # contact logits of s^{t+1} (..., 4); None without a contact head


class CMoEDecoder(nn.Module):
    """Conditional VAE with a phase-gated mixture-of-experts decoder.

    Paper: In-between Motion Generation Based Multi-Style Quadruped Robot
    Locomotion (CMoEs Decoder): encoder(s^t, s^{t+1}) -> z; a gating network
    on the phase p^{t+1} (and z, as in RSMT) blends the experts; the expert
    pool maps (s^t, v^{t+1}, z) to delta s^{t+1}; s^{t+1} = s^t + delta.

    Our representation choices (see :mod:`quadgen.models.state`): s^t enters
    in its own heading frame, the delta is a heading-frame delta, and inputs
    and outputs are normalised by statistics stored in the model
    (:meth:`fit_normalizers`). The encoder sees (s^t, delta) which carries the
    same information as (s^t, s^{t+1}). In train mode z is sampled with the
    reparameterisation trick; in eval mode z = mu.
    """

    config_class = CMoEConfig

    def __init__(self, cfg: CMoEConfig | None = None, **overrides) -> None:
        super().__init__()
        self.cfg = cfg = config_with_overrides(CMoEConfig, cfg, overrides)
        d, v, p, zd = cfg.state_dim, cfg.velocity_dim, cfg.phase_dim, cfg.latent_dim
        self.state_norm = StateNormalizer(d)
        self.delta_norm = StateNormalizer(d)
        self.velocity_norm = StateNormalizer(v)
        self.encoder = mlp(2 * d, cfg.encoder_hidden, 2 * zd)
        self.gate = mlp(p + (zd if cfg.gate_uses_latent else 0), cfg.gate_hidden, cfg.num_experts)
        self.experts = ExpertPool(d + v + zd, cfg.expert_hidden, d, zd, cfg.num_experts, cfg.latent_every_layer)
        if cfg.zero_init_output:
            with torch.no_grad():
                self.experts.layers[-1].weight.zero_()
                self.experts.layers[-1].bias.zero_()
        # built last, so the networks above start from the same weights with or without it
        self.contact = mlp(2 * d + p, cfg.contact_hidden, NUM_FEET) if cfg.contact_head else None

    # ------------------------------------------------------------------ statistics
    @torch.no_grad()
    def fit_normalizers(self, s_t: Tensor, s_next: Tensor, v_next: Tensor) -> None:
        """Fit the input/output statistics on training transitions (..., D), (..., D), (..., V)."""
        self.state_norm.fit(st.relative_state(s_t, s_t))
        self.delta_norm.fit(st.state_delta(s_t, s_next))
        self.velocity_norm.fit(v_next)

    # ------------------------------------------------------------------ pieces
    def encode(self, s_t: Tensor, s_next: Tensor) -> tuple[Tensor, Tensor]:
        x = torch.cat([self.state_norm(st.relative_state(s_t, s_t)),
                       self.delta_norm(st.state_delta(s_t, s_next))], dim=-1)
        mu, logvar = self.encoder(x).chunk(2, dim=-1)
        return mu, logvar

    @staticmethod
    def reparameterize(mu: Tensor, logvar: Tensor) -> Tensor:
        return mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)

    def gate_weights(self, phase_next: Tensor, z: Tensor) -> Tensor:
        """Softmax expert weights (..., K) from p^{t+1} (and z)."""
        x = torch.cat([phase_next, z], dim=-1) if self.cfg.gate_uses_latent else phase_next
        return torch.softmax(self.gate(x), dim=-1)

    def predict_delta(self, s_t: Tensor, v_next: Tensor, phase_next: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
        """Heading-frame delta (physical units) and gate."""
        gate = self.gate_weights(phase_next, z)
        x = torch.cat([self.state_norm(st.relative_state(s_t, s_t)), self.velocity_norm(v_next), z], dim=-1)
        delta = self.delta_norm.denormalize(self.experts(x, z, gate))
        return delta, gate

    def decode(self, s_t: Tensor, v_next: Tensor, phase_next: Tensor, z: Tensor,
               return_gate: bool = False):
        """s^{t+1} from (s^t, v^{t+1}, p^{t+1}, z); used by the sampler with this model frozen."""
        delta, gate = self.predict_delta(s_t, v_next, phase_next, z)
        s_next = st.apply_delta(s_t, delta)
        return (s_next, gate) if return_gate else s_next

    def contact_logits(self, s_t: Tensor, s_next: Tensor, phase_next: Tensor) -> Tensor:
        """Contact logits (..., 4) of the toes at ``s_next`` (FR, FL, RR, RL), from the current state,
        the step to ``s_next`` (both normalised, heading frame) and its phase. Needs ``contact_head``."""
        if self.contact is None:
            raise RuntimeError("CMoEDecoder.contact_logits: the model has no contact head (cmoe.contact_head)")
        x = torch.cat([self.state_norm(st.relative_state(s_t, s_t)),
                       self.delta_norm(st.state_delta(s_t, s_next)), phase_next], dim=-1)
        return self.contact(x)

    def sample_prior(self, shape: Sequence[int], device=None, dtype=None) -> Tensor:
        return torch.randn(*shape, self.cfg.latent_dim, device=device, dtype=dtype)

    def forward(self, s_t: Tensor, s_next: Tensor, v_next: Tensor, phase_next: Tensor) -> CMoEOutput:
        mu, logvar = self.encode(s_t, s_next)
        z = self.reparameterize(mu, logvar) if self.training else mu
        delta, gate = self.predict_delta(s_t, v_next, phase_next, z)
        s_pred = st.apply_delta(s_t, delta)
        contact = self.contact_logits(s_t, s_pred, phase_next) if self.contact is not None else None
        return CMoEOutput(s_pred, delta, mu, logvar, z, gate, contact)


CMoE = CMoEDecoder
