"""First-frame phase predictor for deployment (only start and target frames known).

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Table "Init Phase Prediction Network Architecture".
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor, nn

from quadgen.models import state as st
from quadgen.models.state import StateNormalizer
from quadgen.utils.mapping import config_with_overrides
from quadgen.models.config import (  # noqa: F401 (moved to quadgen.models.config; importable from here too)
    PhasePredictorConfig,
)


class PhasePrediction(NamedTuple):
    phase: Tensor  # (B, 2I) = [A cos 2piS (I), A sin 2piS (I)]
    frequency: Tensor  # (B, I)
    raw: Tensor  # (B, 3I) = [phase (2I), frequency (I)]


class PhasePredictor(nn.Module):
    """Initial phase from a single frame replicated into a sequence.

    Paper: In-between Motion Generation Based Multi-Style Quadruped Robot
    Locomotion (Table: Init Phase Prediction Network Architecture):
    Conv1d(k5, p2, 1024)-BN-ReLU-Dropout(0.4), Conv1d(k3, p1, 1024)-BN-ReLU-
    Dropout(0.4), Conv1d(k3, p1, 1024)-BN-ReLU, Linear(1024 -> PhaseDim x 3).

    Choices where the paper is silent: the conv features are mean-pooled over
    the sequence before the Linear (the copies are identical, only the
    zero-padded ends differ); the 3 outputs per channel are the phase vector
    (A cos 2piS, A sin 2piS) and the frequency F. The input is any per-frame
    feature vector, by default the start state in its own heading frame
    (:meth:`frame_features`), normalised by statistics stored in the model.
    """

    config_class = PhasePredictorConfig

    def __init__(self, cfg: PhasePredictorConfig | None = None, **overrides) -> None:
        super().__init__()
        cfg = config_with_overrides(PhasePredictorConfig, cfg, overrides)
        if len(cfg.kernel_sizes) != len(cfg.paddings):
            raise ValueError("PhasePredictorConfig: kernel_sizes and paddings differ in length")
        self.cfg = cfg
        self.input_norm = StateNormalizer(cfg.input_dim)
        blocks: list[nn.Module] = []
        c_in = cfg.input_dim
        last = len(cfg.kernel_sizes) - 1
        for i, (k, p) in enumerate(zip(cfg.kernel_sizes, cfg.paddings)):
            layers = [nn.Conv1d(c_in, cfg.channels, k, padding=p), nn.BatchNorm1d(cfg.channels), nn.ReLU()]
            if i < last:
                layers.append(nn.Dropout(cfg.dropout))
            blocks.append(nn.Sequential(*layers))
            c_in = cfg.channels
        self.features = nn.Sequential(*blocks)
        self.head = nn.Linear(cfg.channels, 3 * cfg.phase_channels)

    @staticmethod
    def frame_features(s: Tensor) -> Tensor:
        """Default input: the state in its own heading frame (..., D)."""
        return st.relative_state(s, s)

    @torch.no_grad()
    def fit_normalizer(self, frames: Tensor) -> None:
        self.input_norm.fit(frames)

    def forward(self, frame: Tensor) -> PhasePrediction:
        """frame (B, input_dim) -> phase (B, 2I), frequency (B, I)."""
        if frame.shape[-1] != self.cfg.input_dim:
            raise ValueError(f"PhasePredictor expects (B, {self.cfg.input_dim}), got {tuple(frame.shape)}")
        x = self.input_norm(frame).unsqueeze(-1).expand(-1, -1, self.cfg.sequence_length)
        h = self.features(x).mean(-1)
        raw = self.head(h)
        n = self.cfg.phase_channels
        return PhasePrediction(raw[..., : 2 * n], raw[..., 2 * n:], raw)
