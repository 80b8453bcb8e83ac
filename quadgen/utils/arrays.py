"""Small conversions between torch tensors, sequences and NumPy arrays at simulator boundaries."""

from __future__ import annotations

import numpy as np
import torch


def float_vector(x, n: int) -> np.ndarray:
    """``x`` (a tensor, array or sequence of ``n`` numbers, any shape) as a flat float64 array of ``n``."""
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    a = np.asarray(x, dtype=np.float64).reshape(-1)
    if a.shape != (n,):
        raise ValueError(f"expected {n} values, got shape {np.shape(x)}")
    return a
