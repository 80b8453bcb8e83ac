"""The random number generators, threads and device of a training run.

Every network is built and every batch drawn from explicit seeds, so a run (and a resumed run)
is reproducible; the global RNG is only touched inside :func:`seeded`, and restored after.
"""

from __future__ import annotations

import contextlib
import copy

import torch
from torch import Tensor, nn


def torch_device(name: str) -> torch.device:
    """The device a config names: ``"cpu"``, ``"cuda"``, ``"cuda:N"``, or ``"auto"`` (CUDA when available)."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


@contextlib.contextmanager
def seeded(seed: int, device: torch.device):
    """Run a block with the global RNG seeded (reparameterisation, target noise, dropout) and restore it after."""
    devices = [device] if device.type == "cuda" else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(int(seed))
        yield


@contextlib.contextmanager
def torch_threads(n: int | None):
    if not n:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def draw_seed(gen: torch.Generator) -> int:
    return int(torch.randint(0, 2**62, (1,), generator=gen))


def build_seeded(klass, cfg, seed: int) -> nn.Module:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return klass(copy.deepcopy(cfg))


def to_device(batch: dict[str, Tensor], device: torch.device) -> dict[str, Tensor]:
    return {k: v.to(device) for k, v in batch.items()}
