"""In-between sampler: drives the frozen CMoE decoder from a start to a target frame.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Sec. "Sampler Network"; layout of RSMT's sampler (Song et al.
2023), whose encoders / time-to-arrival embedding / target noise follow
Harvey et al. 2020 ("Robust Motion In-betweening").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor, nn

from quadgen.models import state as st
from quadgen.models.cmoe import mlp
from quadgen.models.state import StateNormalizer
from quadgen.utils.mapping import config_with_overrides
from quadgen.models.config import (  # noqa: F401 (moved to quadgen.models.config; importable from here too)
    DEFAULT_STYLES,
    SamplerConfig,
    TARGET_CORRECTIONS,
)


class PLU(nn.Module):
    """Piecewise linear unit (Harvey et al. 2020): max(a(x+c)-c, min(a(x-c)+c, x))."""

    def __init__(self, alpha: float = 0.1, c: float = 1.0) -> None:
        super().__init__()
        self.alpha, self.c = alpha, c

    def forward(self, x: Tensor) -> Tensor:
        a, c = self.alpha, self.c
        return torch.maximum(a * (x + c) - c, torch.minimum(a * (x - c) + c, x))


_ACT = {"plu": PLU, "elu": nn.ELU, "relu": nn.ReLU}


def tta_encoding(tta: Tensor, dim: int, basis: float = 10000.0) -> Tensor:
    """Sinusoidal time-to-arrival embedding (B,) -> (B, dim), transformer-style."""
    half = (dim + 1) // 2
    inv = basis ** (-torch.arange(half, dtype=tta.dtype, device=tta.device) * 2.0 / dim)
    ang = tta.unsqueeze(-1) * inv
    return torch.stack([torch.sin(ang), torch.cos(ang)], dim=-1).flatten(-2)[..., :dim]


def target_correction(states: Tensor, target: Tensor, mode: str = "linear") -> Tensor:
    """Spread the last frame's miss of the target linearly back over the transition.

    ``states`` (B, n, D), ``target`` (B, D): frame k (1..n) moves by
    ``k / n * (target - states[:, -1])`` on root position, root 6D and joint
    angles (the 6D part re-orthonormalised by :func:`state.orthonormalize_6d`),
    so the last frame equals the target and the motion in between keeps its
    shape up to a linear drift. Our addition (the paper's sampler only has a
    last-frame loss); the same idea as the residual-over-interpolation of
    Oreshkin et al. 2022 ("Motion In-betweening via Deep Delta-Interpolator"),
    applied to the output instead of the input. Differentiable.
    """
    if mode == "none":
        return states
    if mode != "linear":
        raise ValueError(f"target correction must be one of {TARGET_CORRECTIONS}, got {mode!r}")
    n = states.shape[1]
    ramp = torch.arange(1, n + 1, device=states.device, dtype=states.dtype).div(n).view(1, n, 1)
    corrected = states + ramp * (target - states[:, -1]).unsqueeze(1)
    return st.orthonormalize_6d(corrected)


class SamplerStep(NamedTuple):
    state: Tensor  # s^{t+1} (B, D)
    phase: Tensor  # p^{t+1} used by the CMoE (advanced/blended) (B, 2I)
    phase_pred: Tensor  # raw predicted phase vector (B, 2I)
    amplitude: Tensor  # (B, I)
    frequency: Tensor  # (B, I)
    latent: Tensor  # z^{t+1} (B, Z)
    velocity: Tensor  # v^{t+1} (B, V), physical units


class SamplerRollout(NamedTuple):
    states: Tensor  # (B, n, D) generated frames 1..n (frame n should reach the target)
    phases: Tensor  # (B, n, 2I)
    phase_pred: Tensor  # (B, n, 2I)
    amplitudes: Tensor  # (B, n, I)
    frequencies: Tensor  # (B, n, I)
    latents: Tensor  # (B, n, Z)
    velocities: Tensor  # (B, n, V)


class InBetweenSampler(nn.Module):
    """Autoregressive sampler predicting (p^{t+1}, z^{t+1}, v^{t+1}) for the CMoE decoder.

    Paper: In-between Motion Generation Based Multi-Style Quadruped Robot
    Locomotion (Sampler Network): encoders of s^t, s^T and s^T - s^t give
    z_in, an LSTM predicts the latent message of s^{t+1}, and a decoder,
    conditioned on the phase p^t, outputs p^{t+1}, z^{t+1} and v^{t+1}.

    Details from RSMT / Harvey et al.: encoders -> 512 -> 256 (PLU), a
    sinusoidal time-to-arrival code added to each embedding, N(0, 0.5) noise
    on the target and offset embeddings scaled by
    clamp((tta - near) / (far - near), 0, 1) in training only, LSTMCell, and
    the next phase = blend of the last phase advanced by 2 pi F dt with the
    predicted one (weight ``phase_blend`` = 0.5), rescaled to amplitude |A|.

    States enter in the heading frame of s^t (:mod:`quadgen.models.state`),
    normalised by statistics stored in the model (:meth:`fit_normalizers`).

    Our addition (not in the paper, where style follows from the phase /
    data): a learned style embedding (gallop, tripod, trotting, pacing, plus
    an "unspecified" entry) fed to the LSTM and to the decoder, so a user can
    choose the gait of a transition.
    """

    config_class = SamplerConfig

    def __init__(self, cfg: SamplerConfig | None = None, **overrides) -> None:
        super().__init__()
        self.cfg = cfg = config_with_overrides(SamplerConfig, cfg, overrides)
        act = _ACT[cfg.activation]
        d, e, n_ph = cfg.state_dim, cfg.embedding_dim, cfg.phase_channels
        self.state_norm = StateNormalizer(d)
        self.target_norm = StateNormalizer(d)
        self.offset_norm = StateNormalizer(d)
        self.velocity_norm = StateNormalizer(cfg.velocity_dim)
        self.state_encoder = mlp(d, [cfg.encoder_hidden], e, act, activate_output=True)
        self.offset_encoder = mlp(d, [cfg.encoder_hidden], e, act, activate_output=True)
        self.target_encoder = mlp(d, [cfg.encoder_hidden], e, act, activate_output=True)
        self.num_styles = len(cfg.style_names)
        style_dim = cfg.style_dim if self.num_styles else 0
        if self.num_styles:
            self.style_embedding = nn.Embedding(self.num_styles + 1, cfg.style_dim)  # last = unspecified
        self.lstm = nn.LSTMCell(3 * e + style_dim, cfg.lstm_hidden)
        self.out_sizes = (2 * n_ph, n_ph, n_ph, cfg.latent_dim, cfg.velocity_dim)
        self.decoder = mlp(cfg.lstm_hidden + 2 * n_ph + style_dim, cfg.decoder_hidden, sum(self.out_sizes), act)

    # ------------------------------------------------------------------ statistics
    @torch.no_grad()
    def fit_normalizers(self, s_t: Tensor, s_target: Tensor, v_next: Tensor) -> None:
        """Fit statistics on samples of current states, their targets and next velocities."""
        rel_t = st.relative_state(s_t, s_t)
        rel_T = st.relative_state(s_target, s_t)
        self.state_norm.fit(rel_t)
        self.target_norm.fit(rel_T)
        self.offset_norm.fit(rel_T - rel_t)
        self.velocity_norm.fit(v_next)

    # ------------------------------------------------------------------ style
    def style_index(self, style, batch: int, device) -> Tensor | None:
        """None / name / index / list of names or indices / tensor -> (B,) indices."""
        if not self.num_styles:
            if style is not None:
                raise ValueError("this sampler has no style conditioning (style_names is empty)")
            return None
        names = list(self.cfg.style_names)

        def one(x) -> int:
            if x is None:
                return self.num_styles
            if isinstance(x, str):
                if x not in names:
                    raise ValueError(f"unknown style {x!r}; known: {names}")
                return names.index(x)
            return int(x)

        if isinstance(style, Tensor):
            idx = style.to(device=device, dtype=torch.long).reshape(-1)
        elif isinstance(style, (list, tuple)):
            idx = torch.tensor([one(x) for x in style], dtype=torch.long, device=device)
        else:
            idx = torch.full((batch,), one(style), dtype=torch.long, device=device)
        if idx.numel() == 1 and batch != 1:
            idx = idx.expand(batch)
        if idx.shape[0] != batch:
            raise ValueError(f"style has {idx.shape[0]} entries for a batch of {batch}")
        if self.training and self.cfg.style_dropout > 0:
            drop = torch.rand(batch, device=device) < self.cfg.style_dropout
            idx = torch.where(drop, torch.full_like(idx, self.num_styles), idx)
        return idx

    def style_features(self, style_idx: Tensor | None, like: Tensor) -> Tensor:
        """Style embedding (B, E) of style indices (B,), or an empty (B, 0) without style input."""
        if style_idx is None:
            return like.new_zeros(like.shape[0], 0)
        return self.style_embedding(style_idx).to(like.dtype)

    # ------------------------------------------------------------------ one step
    def init_hidden(self, batch: int, device=None, dtype=None) -> tuple[Tensor, Tensor]:
        h = torch.zeros(batch, self.cfg.lstm_hidden, device=device, dtype=dtype)
        return h, h.clone()

    def step_core(self, s_t: Tensor, phase_t: Tensor, s_target: Tensor, tta: Tensor,
              hidden: tuple[Tensor, Tensor], style_feat: Tensor):
        """One LSTM step: ``((phase, amplitude, frequency, latent, normalised velocity), hidden)`` from
        the frame ``s_t``, its phase, the target and the time to arrival (the loop of :meth:`rollout`)."""
        cfg = self.cfg
        rel_t = st.relative_state(s_t, s_t)
        rel_T = st.relative_state(s_target, s_t)
        e_s = self.state_encoder(self.state_norm(rel_t))
        e_o = self.offset_encoder(self.offset_norm(rel_T - rel_t))
        e_T = self.target_encoder(self.target_norm(rel_T))
        tta_in = tta if cfg.max_tta is None else tta.clamp(max=cfg.max_tta)
        z_tta = tta_encoding(tta_in, cfg.embedding_dim, cfg.tta_basis)
        e_s, e_o, e_T = e_s + z_tta, e_o + z_tta, e_T + z_tta
        if self.training and cfg.target_noise_std > 0:
            span = max(cfg.noise_tta_far - cfg.noise_tta_near, 1e-6)
            scale = ((tta - cfg.noise_tta_near) / span).clamp(0.0, 1.0).unsqueeze(-1)
            noise = torch.randn_like(e_T) * cfg.target_noise_std * scale
            e_o, e_T = e_o + noise, e_T + noise
        h, c = self.lstm(torch.cat([e_s, e_o, e_T, style_feat], dim=-1), hidden)
        out = self.decoder(torch.cat([h, phase_t, style_feat], dim=-1))
        return out.split(self.out_sizes, dim=-1), (h, c)

    def advance_phase(self, phase_t: Tensor, phase_pred: Tensor, amplitude: Tensor, frequency: Tensor) -> Tensor:
        """Blend the last phase advanced by 2 pi F dt with the predicted phase (both (B, 2I))."""
        n = self.cfg.phase_channels
        cos_t, sin_t = phase_t[..., :n], phase_t[..., n:]
        theta = torch.atan2(sin_t, cos_t) + 2.0 * math.pi * frequency * self.cfg.dt
        amp = amplitude.abs()
        advanced = torch.cat([amp * torch.cos(theta), amp * torch.sin(theta)], dim=-1)
        w = self.cfg.phase_blend
        mix = w * advanced + (1.0 - w) * phase_pred
        mx, my = mix[..., :n], mix[..., n:]
        norm = torch.sqrt(mx**2 + my**2 + 1e-12)
        return torch.cat([amp * mx / norm, amp * my / norm], dim=-1)

    def step(self, cmoe, s_t: Tensor, phase_t: Tensor, s_target: Tensor, tta: Tensor,
             hidden: tuple[Tensor, Tensor], style_feat: Tensor) -> tuple[SamplerStep, tuple[Tensor, Tensor]]:
        (ph, amp, freq, z, v_n), hidden = self.step_core(s_t, phase_t, s_target, tta, hidden, style_feat)
        phase_next = self.advance_phase(phase_t, ph, amp, freq)
        v = self.velocity_norm.denormalize(v_n)
        s_next = cmoe.decode(s_t, v, phase_next, z)
        return SamplerStep(s_next, phase_next, ph, amp, freq, z, v), hidden

    # ------------------------------------------------------------------ rollout
    def rollout(self, cmoe, s_start: Tensor, phase_start: Tensor, s_target: Tensor, n_frames: int,
                style=None) -> SamplerRollout:
        """Generate ``n_frames`` frames after the start; frame ``n_frames`` is the target's time.

        ``s_start`` (B, D) and ``phase_start`` (B, 2I), or context sequences
        (B, C, D) / (B, C, 2I): the first C-1 frames only warm up the LSTM
        (RSMT uses 10 context frames), generation starts from the last one.
        Time-to-arrival of the step producing frame k+1 is ``n_frames - k``.
        Differentiable (for training with ``cmoe`` frozen); deterministic in
        eval mode.
        """
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        if s_start.dim() == 2:
            s_start, phase_start = s_start.unsqueeze(1), phase_start.unsqueeze(1)
        B, C = s_start.shape[:2]
        device, dtype = s_start.device, s_start.dtype
        style_feat = self.style_features(self.style_index(style, B, device), s_start)
        hidden = self.init_hidden(B, device, dtype)
        for k in range(C - 1):
            tta = torch.full((B,), float(n_frames + C - 1 - k), device=device, dtype=dtype)
            _, hidden = self.step_core(s_start[:, k], phase_start[:, k], s_target, tta, hidden, style_feat)
        s, p = s_start[:, -1], phase_start[:, -1]
        steps: list[SamplerStep] = []
        for k in range(n_frames):
            tta = torch.full((B,), float(n_frames - k), device=device, dtype=dtype)
            out, hidden = self.step(cmoe, s, p, s_target, tta, hidden, style_feat)
            steps.append(out)
            s, p = out.state, out.phase
        roll = SamplerRollout(*(torch.stack(f, dim=1) for f in zip(*steps)))
        return roll._replace(states=target_correction(roll.states, s_target, self.cfg.target_correction))


Sampler = InBetweenSampler
