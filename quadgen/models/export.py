"""The trained generator as one tensor-in, tensor-out module, for model registries.

MLflow (and ONNX-like consumers) want a single input and output. The packed
input row is ``[start state (21), target state (21), style one-hot (G)]``;
an all-zero style means "unspecified". The output is the generated states
``(B, n_frames, 21)`` in the layout of :mod:`quadgen.models.state`.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from quadgen.models import state as st


class InbetweenExport(nn.Module):
    def __init__(self, generator, n_frames: int) -> None:
        super().__init__()
        self.generator = generator
        self.n_frames = int(n_frames)
        self.gaits = tuple(generator.gaits)
        # Registered so that mlflow.pytorch saves the networks with the wrapper.
        self.networks = nn.ModuleList(generator.modules())

    @property
    def input_dim(self) -> int:
        return 2 * st.STATE_DIM + len(self.gaits)

    def pack(self, start: Tensor, target: Tensor, style: list[str | None]) -> Tensor:
        onehot = torch.zeros(start.shape[0], len(self.gaits), dtype=start.dtype)
        for i, name in enumerate(style):
            if name is not None:
                onehot[i, self.gaits.index(name)] = 1.0
        return torch.cat([start, target, onehot], dim=-1)

    def forward(self, packed: Tensor) -> Tensor:
        packed = torch.as_tensor(packed, dtype=torch.float32)
        if packed.dim() != 2 or packed.shape[-1] != self.input_dim:
            raise ValueError(f"input must be (B, {self.input_dim}), got {tuple(packed.shape)}")
        start = packed[:, : st.STATE_DIM]
        target = packed[:, st.STATE_DIM : 2 * st.STATE_DIM]
        onehot = packed[:, 2 * st.STATE_DIM :]
        specified = onehot.max(dim=-1).values > 0
        if not specified.any():
            return self.generator.generate(start, target, self.n_frames, None)
        if not specified.all():
            raise ValueError("mixed specified and unspecified styles in one batch; split the batch")
        style = [self.gaits[i] for i in onehot.argmax(-1).tolist()]
        return self.generator.generate(start, target, self.n_frames, style)
