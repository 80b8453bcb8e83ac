"""Periodic Autoencoder (PAE) producing the phase manifold.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Sec. "PAE Network" -- DeepPhase's PAE (Starke et al. 2022)
with joint angular velocities as input instead of 3D keypoint velocities,
and I = 5 latent phase channels.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from quadgen.models.state import StateNormalizer
from quadgen.utils.mapping import config_with_overrides
from quadgen.models.config import (  # noqa: F401 (moved to quadgen.models.config; importable from here too)
    PAEConfig,
)


class PhaseParameters(NamedTuple):
    """Per-channel parameters of the latent curves, each (..., I)."""

    amplitude: Tensor  # A
    frequency: Tensor  # F, Hz
    offset: Tensor  # B
    shift: Tensor  # S, cycles in (-0.5, 0.5]; the phase at the window centre is 2 pi S


class PhaseManifold(NamedTuple):
    amplitude: Tensor  # (..., I)
    frequency: Tensor  # (..., I)
    offset: Tensor  # (..., I)
    shift: Tensor  # (..., I)
    phase: Tensor  # (..., 2 I) = [A cos 2piS (I), A sin 2piS (I)]


class PAEOutput(NamedTuple):
    reconstruction: Tensor  # (B, C_in, N)
    target: Tensor  # (B, C_in, N) preprocessed input; loss = MSE(reconstruction, target)
    latent: Tensor  # (B, I, N) encoder curves
    signal: Tensor  # (B, I, N) parametric curves A sin(2 pi (F t + S)) + B
    params: PhaseParameters


def phase_vector(amplitude: Tensor, shift: Tensor) -> Tensor:
    """(A cos 2piS, A sin 2piS) laid out as [cos block (I), sin block (I)] -> (..., 2I)."""
    angle = 2.0 * math.pi * shift
    return torch.cat([amplitude * torch.cos(angle), amplitude * torch.sin(angle)], dim=-1)


def fft_parameters(latent: Tensor, freqs: Tensor, eps: float = 1e-12) -> tuple[Tensor, Tensor, Tensor]:
    """Frequency, amplitude and offset of curves (..., N) from their real FFT.

    ``freqs`` (N // 2,) are the frequencies of the non-DC bins. With the
    power spectrum ``P_k = |X_k|^2`` of the non-DC bins:
    ``F = sum f_k P_k / sum P_k``, ``A = 2 sqrt(sum P_k) / N``, ``B = X_0 / N``.
    A sine of amplitude a on an exact FFT bin k gives F = f_k, A = a exactly.
    """
    n = latent.shape[-1]
    spec = torch.fft.rfft(latent, dim=-1)
    power = (spec.real**2 + spec.imag**2)[..., 1:]
    total = power.sum(-1)
    frequency = (power * freqs).sum(-1) / total.clamp_min(eps)
    amplitude = 2.0 * torch.sqrt(total + eps) / n
    offset = spec.real[..., 0] / n
    return frequency, amplitude, offset


class PeriodicAutoencoder(nn.Module):
    """DeepPhase PAE on joint angular velocity windows.

    Paper: In-between Motion Generation Based Multi-Style Quadruped Robot
    Locomotion (PAE Network); architecture of Starke et al. 2022:
    Conv1d(C_in -> C_in/3) BN tanh, Conv1d(-> I) BN tanh ('same' padding,
    kernel = window); FFT of each latent curve gives (A, F, B), a per-channel
    Linear(N -> 2) + atan2 gives S; the parametric curves
    ``A sin(2 pi (F t + S)) + B`` (t in seconds, centred on the window, i.e.
    [-1, 1] s for 61 frames at 30 fps) are decoded by mirrored convolutions.

    Input windows are ``(B, C_in, N)``. They are normalised per channel by
    :attr:`input_norm` (fitted statistics stored in the checkpoint) and,
    with ``center_windows``, centred per window.
    """

    config_class = PAEConfig

    def __init__(self, cfg: PAEConfig | None = None, **overrides) -> None:
        super().__init__()
        self.cfg = cfg = config_with_overrides(PAEConfig, cfg, overrides)
        c_in, n_phase, n = cfg.input_channels, cfg.phase_channels, cfg.window
        hidden = cfg.hidden_channels or max(1, c_in // 3)
        pad = "same"
        self.input_norm = StateNormalizer(c_in)
        self.encoder = nn.Sequential(
            nn.Conv1d(c_in, hidden, n, padding=pad),
            nn.BatchNorm1d(hidden),
            nn.Tanh(),
            nn.Conv1d(hidden, n_phase, n, padding=pad),
            nn.BatchNorm1d(n_phase),
            nn.Tanh(),
        )
        # Per-channel Linear(N -> 2), as one batched parameter.
        bound = 1.0 / math.sqrt(n)
        self.shift_weight = nn.Parameter(torch.empty(n_phase, n, 2).uniform_(-bound, bound))
        self.shift_bias = nn.Parameter(torch.empty(n_phase, 2).uniform_(-bound, bound))
        self.decoder = nn.Sequential(
            nn.Conv1d(n_phase, hidden, n, padding=pad),
            nn.BatchNorm1d(hidden),
            nn.Tanh(),
            nn.Conv1d(hidden, c_in, n, padding=pad),
        )
        t = (torch.arange(n, dtype=torch.float32) - (n - 1) / 2.0) / cfg.fps
        self.register_buffer("time", t, persistent=False)
        freqs = torch.fft.rfftfreq(n, d=1.0 / cfg.fps, dtype=torch.float64)[1:].to(torch.float32)
        self.register_buffer("freqs", freqs, persistent=False)

    # ------------------------------------------------------------------ pieces
    def preprocess(self, windows: Tensor) -> Tensor:
        """Raw windows (B, C_in, N) -> network input (normalised, optionally centred)."""
        self._check(windows)
        x = self.input_norm(windows.transpose(-1, -2)).transpose(-1, -2)
        if self.cfg.center_windows:
            x = x - x.mean(-1, keepdim=True)
        return x

    def phase_parameters(self, latent: Tensor) -> PhaseParameters:
        """(A, F, B, S) of latent curves (..., I, N)."""
        frequency, amplitude, offset = fft_parameters(latent, self.freqs.to(latent.dtype), self.cfg.fft_eps)
        v = torch.einsum("...cn,cno->...co", latent, self.shift_weight.to(latent.dtype))
        v = v + self.shift_bias.to(latent.dtype)
        shift = torch.atan2(v[..., 1], v[..., 0]) / (2.0 * math.pi)
        return PhaseParameters(amplitude, frequency, offset, shift)

    def parametric_signal(self, params: PhaseParameters) -> Tensor:
        """A sin(2 pi (F t + S)) + B on the window's time axis -> (..., I, N)."""
        t = self.time.to(params.amplitude.dtype)
        a, f, b, s = (p.unsqueeze(-1) for p in params)
        return a * torch.sin(2.0 * math.pi * (f * t + s)) + b

    def forward(self, windows: Tensor) -> PAEOutput:
        x = self.preprocess(windows)
        latent = self.encoder(x)
        params = self.phase_parameters(latent)
        signal = self.parametric_signal(params)
        recon = self.decoder(signal)
        return PAEOutput(recon, x, latent, signal, params)

    # ------------------------------------------------------------------ manifold
    def phase_manifold(self, windows: Tensor) -> PhaseManifold:
        """Phase manifold at the centre of each window (B, C_in, N)."""
        latent = self.encoder(self.preprocess(windows))
        a, f, b, s = self.phase_parameters(latent)
        return PhaseManifold(a, f, b, s, phase_vector(a, s))

    @torch.no_grad()
    def sequence_manifold(self, joint_vel: Tensor, batch_size: int = 4096) -> PhaseManifold:
        """Phase manifold of every frame of sequences ``(..., T, C_in)`` (time-major).

        A window is centred on every frame (edges padded by repeating the end
        frames), all windows are made at once with ``unfold`` and evaluated in
        eval mode in chunks of ``batch_size``. Returns fields ``(..., T, I)``
        and phase ``(..., T, 2I)``.
        """
        lead, T, C = joint_vel.shape[:-2], joint_vel.shape[-2], joint_vel.shape[-1]
        if C != self.cfg.input_channels:
            raise ValueError(f"PAE.sequence_manifold: {C} channels, expected {self.cfg.input_channels}")
        n = self.cfg.window
        left, right = (n - 1) // 2, n - 1 - (n - 1) // 2
        x = joint_vel.reshape(-1, T, C).transpose(1, 2)  # (M, C, T)
        x = F.pad(x, (left, right), mode="replicate")
        win = x.unfold(-1, n, 1).permute(0, 2, 1, 3).reshape(-1, C, n)  # (M*T, C, N)
        was_training = self.training
        self.eval()
        try:
            parts = [self.phase_manifold(chunk) for chunk in win.split(batch_size)]
        finally:
            self.train(was_training)
        fields = [torch.cat([p[i] for p in parts], 0) for i in range(5)]
        return PhaseManifold(*(f.reshape(lead + (T, f.shape[-1])) for f in fields))

    def _check(self, windows: Tensor) -> None:
        c, n = self.cfg.input_channels, self.cfg.window
        if windows.dim() != 3 or windows.shape[1] != c or windows.shape[2] != n:
            raise ValueError(f"PAE expects windows (B, {c}, {n}), got {tuple(windows.shape)}")


PAE = PeriodicAutoencoder
