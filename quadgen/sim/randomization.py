"""Domain randomisation (REFERENCE.md section 3): friction, trunk mass and PD
gains drawn per robot at each of its resets, and random horizontal pushes on a
timer. Switched off as a whole by ``RandomizationConfig.enabled`` or per
effect by its own flag.
"""

from __future__ import annotations

import torch
from torch import Tensor

from quadgen.sim.backend import SimBackend
from quadgen.sim.config import RandomizationConfig


class Randomizer:
    def __init__(self, cfg: RandomizationConfig, backend: SimBackend, kp: float, kd: float, step_dt: float,
                 generator: torch.Generator) -> None:
        self.cfg = cfg
        self.backend = backend
        self.kp, self.kd = float(kp), float(kd)
        self.generator = generator
        self.push_steps = max(1, round(cfg.push_interval_s / step_dt))

    def _uniform(self, n: int, lo_hi: tuple[float, float], cols: int | None = None) -> Tensor:
        shape = (n,) if cols is None else (n, cols)
        lo, hi = lo_hi
        return lo + (hi - lo) * torch.rand(shape, generator=self.generator)

    def on_reset(self, env_ids: Tensor) -> None:
        cfg = self.cfg
        if not cfg.enabled or env_ids.numel() == 0:
            return
        ids = env_ids.cpu()
        n = ids.numel()
        if cfg.randomize_friction:
            self.backend.set_friction(ids, self._uniform(n, cfg.friction_range))
        if cfg.randomize_base_mass:
            self.backend.set_added_base_mass(ids, self._uniform(n, cfg.added_base_mass_range))
        if cfg.randomize_gains:
            self.backend.set_pd_gains(ids, self.kp * self._uniform(n, cfg.kp_scale_range, 12),
                                      self.kd * self._uniform(n, cfg.kd_scale_range, 12))

    def on_step(self, episode_length: Tensor) -> int:
        """Push the robots whose episode step count is a multiple of the push interval; returns how many."""
        if not (self.cfg.enabled and self.cfg.push_robots):
            return 0
        due = ((episode_length % self.push_steps) == 0).nonzero().squeeze(1).cpu()
        if due.numel() == 0:
            return 0
        v = self.cfg.push_max_vel_xy
        kick = torch.zeros(due.numel(), 3)
        kick[:, :2] = self._uniform(due.numel(), (-v, v), 2)
        self.backend.push(due, kick)
        return int(due.numel())
