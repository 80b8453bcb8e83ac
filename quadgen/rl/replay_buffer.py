"""Fixed-capacity circular buffer of policy transitions (s, s') for the AMP discriminator.

The discriminator is trained on policy samples from many past rollouts, not
only the latest one (Escontrela et al. 2022 keep 1e6 transitions), which
keeps it from chasing the current policy. The storage is allocated once with
``torch.empty`` so an unused capacity costs address space, not memory.
"""

from __future__ import annotations

import torch
from torch import Tensor


class ReplayBuffer:
    def __init__(self, obs_dim: int, capacity: int = 1_000_000, device: str | torch.device = "cpu") -> None:
        if capacity < 1:
            raise ValueError(f"replay buffer capacity must be at least 1, got {capacity}")
        self.obs_dim = int(obs_dim)
        self.capacity = int(capacity)
        self.device = torch.device(device)
        self.states = torch.empty(self.capacity, self.obs_dim, device=self.device)
        self.next_states = torch.empty(self.capacity, self.obs_dim, device=self.device)
        self._cursor = 0  # where the next row goes
        self._size = 0
        self.total_inserted = 0

    def __len__(self) -> int:
        return self._size

    def insert(self, s: Tensor, s_next: Tensor) -> None:
        """Append a batch (n, obs_dim) of pairs, overwriting the oldest when full."""
        if s.ndim != 2 or s.shape[1] != self.obs_dim or s_next.shape != s.shape:
            raise ValueError(f"replay buffer expects s and s' of shape (n, {self.obs_dim}), "
                             f"got {tuple(s.shape)} and {tuple(s_next.shape)}")
        n = s.shape[0]
        self.total_inserted += n
        if n > self.capacity:  # only the newest rows survive anyway
            s, s_next = s[-self.capacity:], s_next[-self.capacity:]
            # keep the ring order as if all n rows had been written one after the other
            self._cursor = (self._cursor + n - self.capacity) % self.capacity
            n = self.capacity
        index = (self._cursor + torch.arange(n, device=self.device)) % self.capacity
        self.states[index] = s.to(self.device, self.states.dtype)
        self.next_states[index] = s_next.to(self.device, self.next_states.dtype)
        self._cursor = (self._cursor + n) % self.capacity
        self._size = min(self._size + n, self.capacity)

    def sample(self, n: int, generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """``n`` pairs drawn uniformly (with replacement) from what the buffer holds."""
        if self._size == 0:
            raise RuntimeError("replay buffer is empty: insert policy transitions before sampling")
        index = torch.randint(0, self._size, (n,), device=self.device, generator=generator)
        return self.states[index], self.next_states[index]

    def clear(self) -> None:
        self._cursor = 0
        self._size = 0
