"""The trained motion generator: its four networks, one batched in-between rollout, the benchmark's model.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion": the sampler drives the frozen CMoE decoder from a start frame
to a target frame; the first frame's phase comes from the phase predictor
(deployment: only start and target are known) or, when context frames are
given, from the PAE phase manifold of the context. The user API over clips
(``inbetween``, ``generate_dataset``) is :mod:`quadgen.stages.generate`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import torch
from torch import Tensor

from quadgen.models import state as st
from quadgen.models.foot_lock import FootLockConfig, lock_feet
from quadgen.models.sampler import target_correction
from quadgen.training.generator import GENERATOR_FORMAT
from quadgen.training.generator import NETWORKS as GENERATOR_NETWORKS
from quadgen.training.pipeline import TrainedInbetweenModel
from quadgen.training.sequences import predictor_features


@dataclass
class Generator(TrainedInbetweenModel):
    """The four trained networks (eval mode) and what they were trained on: the PAE, CMoE and sampler of
    :class:`~quadgen.training.pipeline.TrainedInbetweenModel` and the first-frame phase predictor."""

    NETWORKS = GENERATOR_NETWORKS

    phase_predictor: torch.nn.Module

    @property
    def predictor_styles(self) -> int:
        """Number of style one-hot inputs of the phase predictor (0: state only)."""
        return int(self.phase_predictor.cfg.input_dim) - st.STATE_DIM

    # ------------------------------------------------------------ styles
    def style_indices(self, style, batch: int) -> Tensor:
        """None / name / list of names -> (B,) indices; len(gaits) is "unspecified"."""
        idx = self.sampler.style_index(style, batch, self.device)
        if idx is None:
            return torch.full((batch,), len(self.gaits), dtype=torch.long, device=self.device)
        return idx

    # ------------------------------------------------------------ phases
    @torch.inference_mode()
    def predict_phase(self, start: Tensor, style_idx: Tensor | None = None) -> Tensor:
        """First-frame phase vector (B, 2I) of start states (B, 21) from the phase predictor."""
        start = start.to(self.device, torch.float32)
        feats = predictor_features(start, style_idx, self.predictor_styles)
        return self.phase_predictor(feats).phase

    @torch.inference_mode()
    def context_phases(self, context: Tensor) -> Tensor:
        """Phase vectors (B, C, 2I) of context state sequences (B, C, 21) from the PAE.

        Only the context itself is used (its ends padded by repetition, as
        for every PAE window), so no frame after the start leaks in.
        """
        context = context.to(self.device, torch.float32)
        jv = st.joint_velocity(context[..., st.JOINTS], 1.0 / self.fps)
        return self.pae.sequence_manifold(jv).phase

    # ------------------------------------------------------------ generation
    @torch.inference_mode()
    def generate(self, start: Tensor, target: Tensor, n_frames: int, style=None, *, context_phase: Tensor | None = None,
                 phase_source: str = "auto", latent_noise: float = 0.0, seed: int | None = None,
                 batch_size: int = 4096, foot_lock: FootLockConfig | None = None,
                 progress: Callable[[int, int], None] | None = None) -> Tensor:
        """Generated states (B, n_frames, 21) from start states (B, 21) or contexts (B, C, 21) to targets (B, 21).

        ``phase_source``: "predictor" (phase predictor on the start frame;
        with a context its earlier frames then only warm up the LSTM, their
        phases are taken from the PAE), "context" (PAE on the context), or
        "auto" (context when C > 1 else predictor). ``context_phase``
        (B, C, 2I) overrides both. ``latent_noise`` adds N(0, sigma^2) to
        the sampler's latent z at every step (variety; 0 = deterministic).
        ``foot_lock`` (enabled): planted toes pinned by leg IK afterwards
        (:func:`quadgen.models.foot_lock.lock_feet`; the trunk is unchanged).
        ``progress(frames_done, frames_total)`` is called after every frame of every batch.
        """
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        start = start.to(self.device, torch.float32)
        target = target.to(self.device, torch.float32)
        if start.dim() == 2:
            start = start.unsqueeze(1)
        if start.dim() != 3 or start.shape[-1] != st.STATE_DIM:
            raise ValueError(f"start must be (B, {st.STATE_DIM}) or (B, C, {st.STATE_DIM}), got {tuple(start.shape)}")
        if target.shape != (start.shape[0], st.STATE_DIM):
            raise ValueError(f"target must be ({start.shape[0]}, {st.STATE_DIM}), got {tuple(target.shape)}")
        B, C = start.shape[:2]
        style_idx = self.style_indices(style, B)
        if context_phase is None:
            src = phase_source if phase_source != "auto" else ("context" if C > 1 else "predictor")
            if src == "predictor":
                first = self.predict_phase(start[:, -1], style_idx)
                if C > 1:
                    context_phase = torch.cat([self.context_phases(start)[:, :-1], first.unsqueeze(1)], dim=1)
                else:
                    context_phase = first.unsqueeze(1)
            elif src == "context":
                context_phase = self.context_phases(start)
            else:
                raise ValueError(f"phase_source must be 'auto', 'predictor' or 'context', got {phase_source!r}")
        context_phase = context_phase.to(self.device, torch.float32)
        sampler_style = style_idx.clamp(max=len(self.gaits)) if self.sampler.num_styles else None
        outs = []
        gen = torch.Generator(device=self.device).manual_seed(int(seed)) if seed is not None else None
        batches = range(0, B, batch_size)
        for j, i in enumerate(batches):
            sl = slice(i, i + batch_size)
            step = None if progress is None else (lambda k, j=j: progress(j * n_frames + k, len(batches) * n_frames))
            out = self._rollout(start[sl], context_phase[sl], target[sl], n_frames,
                                None if sampler_style is None else sampler_style[sl], latent_noise, gen, step)
            if foot_lock is not None and foot_lock.enabled:
                out = lock_feet(out, start[sl, -1], self.robot, foot_lock)
            outs.append(out)
        return torch.cat(outs, 0)

    def _rollout(self, ctx: Tensor, ctx_phase: Tensor, target: Tensor, n: int, style_idx: Tensor | None,
                 latent_noise: float, gen: torch.Generator | None,
                 progress: Callable[[int], None] | None = None) -> Tensor:
        if self.fast:
            out = self.fused_rollout()(ctx, ctx_phase, target, n, style_idx, latent_noise, gen, progress)
        else:
            out = self.reference_rollout(ctx, ctx_phase, target, n, style_idx, latent_noise, gen, progress)
        # the sampler was trained through the same correction (InBetweenSampler.rollout)
        return target_correction(out, target, self.sampler.cfg.target_correction)

    def reference_rollout(self, ctx: Tensor, ctx_phase: Tensor, target: Tensor, n: int, style_idx: Tensor | None,
                          latent_noise: float = 0.0, gen: torch.Generator | None = None,
                          progress: Callable[[int], None] | None = None) -> Tensor:
        """The sampler's autoregressive loop through the model modules (the maths of ``Sampler.rollout``)."""
        sp, cm = self.sampler, self.cmoe
        B, C = ctx.shape[:2]
        feat = sp.style_features(style_idx, ctx)
        hidden = sp.init_hidden(B, self.device, ctx.dtype)
        for k in range(C - 1):
            tta = torch.full((B,), float(n + C - 1 - k), device=self.device, dtype=ctx.dtype)
            _, hidden = sp.step_core(ctx[:, k], ctx_phase[:, k], target, tta, hidden, feat)
        s, p = ctx[:, -1], ctx_phase[:, -1]
        out = torch.empty(B, n, st.STATE_DIM, device=self.device, dtype=ctx.dtype)
        for k in range(n):
            tta = torch.full((B,), float(n - k), device=self.device, dtype=ctx.dtype)
            (ph, amp, freq, z, v_n), hidden = sp.step_core(s, p, target, tta, hidden, feat)
            if latent_noise > 0:
                z = z + latent_noise * torch.randn(z.shape, generator=gen, device=self.device, dtype=z.dtype)
            p = sp.advance_phase(p, ph, amp, freq)
            s = cm.decode(s, sp.velocity_norm.denormalize(v_n), p, z)
            out[:, k] = s
            if progress is not None:
                progress(k + 1)
        return out

    def as_model(self, phase_source: str = "auto", foot_lock: FootLockConfig | None = None):
        """A callable ``(context_states, target_state, n_frames, gait) -> states (B, n, 21)`` for
        :func:`quadgen.metrics.inbetween.evaluate_inbetween`."""

        def model(context: Tensor, target: Tensor, n_frames: int, gait: str) -> Tensor:
            return self.generate(context, target, n_frames, gait, phase_source=phase_source, foot_lock=foot_lock)

        return model


def load_generator(path_or_dir: str | Path, device: str | torch.device = "cpu") -> Generator:
    """Load the four networks listed in ``generator.json`` (a directory holding it, or the file itself)."""
    return Generator.load(path_or_dir, device, "generator.json", GENERATOR_FORMAT,
                          "quadgen.training.generator.train_generator")
