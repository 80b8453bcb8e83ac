"""The trained RSMT baseline at inference: its three networks, frozen, and its run document ``rsmt.json``."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor

from quadgen.baselines.rsmt_keypoints import keypoint_velocity
from quadgen.models import state as st
from quadgen.models.sampler import target_correction
from quadgen.robots.spec import get_kinematics
from quadgen.training.pipeline import TrainedInbetweenModel

log = logging.getLogger(__name__)

#: the format of the run document that :func:`quadgen.baselines.rsmt.train_rsmt` writes and :func:`load_rsmt` reads
RSMT_FORMAT = "quadgen.rsmt"
RSMT_VERSION = 1


@dataclass
class RSMTModel(TrainedInbetweenModel):
    """The three trained RSMT networks (eval mode) and what they were trained on
    (:class:`~quadgen.training.pipeline.TrainedInbetweenModel`, whose :attr:`NETWORKS` are RSMT's;
    ``fast=False``: ``Sampler.rollout``)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.sampler.num_styles:
            raise ValueError("an RSMT sampler has no style conditioning")
        self.kin = get_kinematics(self.robot)
        if self.pae.cfg.input_channels != 3 * self.kin.num_links:
            raise ValueError(f"PAE has {self.pae.cfg.input_channels} input channels; the keypoint velocities of "
                             f"{self.robot} have {3 * self.kin.num_links}")
        self._warned_context: set[int] = set()

    @torch.inference_mode()
    def context_phases(self, context: Tensor) -> Tensor:
        """Phase vectors (B, C, 2I) of context states (B, C, 21): the PAE on the context's keypoint velocities only."""
        context = context.to(self.device, torch.float32)
        return self.pae.sequence_manifold(keypoint_velocity(context, self.kin, 1.0 / self.fps)).phase

    @torch.inference_mode()
    def generate(self, context: Tensor, target: Tensor, n_frames: int, *, context_phase: Tensor | None = None,
                 batch_size: int = 4096) -> Tensor:
        """Generated states (B, n_frames, 21) after context states (B, C, 21), C >= 2, towards targets (B, 21)."""
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        context = context.to(self.device, torch.float32)
        target = target.to(self.device, torch.float32)
        if context.dim() != 3 or context.shape[-1] != st.STATE_DIM:
            raise ValueError(f"RSMT needs context states (B, C, {st.STATE_DIM}), got {tuple(context.shape)}")
        B, C = context.shape[:2]
        if C < 2:
            raise ValueError("RSMT takes its phase from the PAE on the context frames and has no first-frame "
                             f"predictor: give at least 2 context frames (trained with {self.context_frames}), got {C}")
        if target.shape != (B, st.STATE_DIM):
            raise ValueError(f"target must be ({B}, {st.STATE_DIM}), got {tuple(target.shape)}")
        if C != self.context_frames and C not in self._warned_context:
            self._warned_context.add(C)
            log.warning("RSMT was trained with %d context frames, evaluated with %d", self.context_frames, C)
        if context_phase is None:
            context_phase = self.context_phases(context)
        context_phase = context_phase.to(self.device, torch.float32)
        outs = []
        for i in range(0, B, batch_size):
            sl = slice(i, i + batch_size)
            outs.append(self._rollout(context[sl], context_phase[sl], target[sl], n_frames))
        return torch.cat(outs, 0)

    def _rollout(self, ctx: Tensor, ctx_phase: Tensor, target: Tensor, n: int) -> Tensor:
        if self.fast:
            # the fused loop is the raw rollout; the sampler's own correction (``none`` for RSMT, ``linear``
            # for Table I's rsmt_corrected arm) is applied as Sampler.rollout applies it in training
            out = self.fused_rollout()(ctx, ctx_phase, target, n, None)
            return target_correction(out, target, self.sampler.cfg.target_correction)
        return self.sampler.rollout(self.cmoe, ctx, ctx_phase, target, n, style=None).states

    def as_model(self):
        """A callable ``(context (B, C, 21), target (B, 21), n_frames, gait) -> states (B, n, 21)`` for
        :func:`quadgen.metrics.inbetween.evaluate_inbetween`; ``gait`` is ignored (RSMT has no style input)."""

        def model(context: Tensor, target: Tensor, n_frames: int, gait: str | None = None) -> Tensor:
            return self.generate(context, target, n_frames)

        return model


def load_rsmt(path_or_dir: str | Path, device: str | torch.device = "cpu") -> RSMTModel:
    """Load the networks listed in ``rsmt.json`` (a directory holding it, or the file itself)."""
    return RSMTModel.load(path_or_dir, device, "rsmt.json", RSMT_FORMAT, "quadgen.baselines.rsmt.train_rsmt")
