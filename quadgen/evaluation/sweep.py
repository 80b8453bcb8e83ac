"""Command sweeps for policy evaluation: which fixed commands, how many episodes, how long.

A sweep varies the axes named in :attr:`SweepConfig.axes` (``vx``, ``vy``,
``yaw_rate``) over evenly spaced points of a gait's command ranges, either one
axis at a time (the others at their neutral value: 0 clipped into the range)
or as the full grid, and runs ``episodes_per_command`` episodes of each
command. Build from a config mapping with
``quadgen.stages.config.build_component(SweepConfig, values, "evaluation.sweep")``.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor
from quadgen.evaluation.config import (  # noqa: F401 (moved to quadgen.evaluation.config; importable from here too)
    AXES,
    SweepConfig,
)


@dataclass
class CommandRanges:
    """The commands a gait's policy was trained for (m/s, m/s, rad/s)."""

    lin_vel_x: tuple[float, float] = (-1.0, 2.0)
    lin_vel_y: tuple[float, float] = (-0.3, 0.3)
    yaw_rate: tuple[float, float] = (-1.57, 1.57)

    def __post_init__(self) -> None:
        for name in ("lin_vel_x", "lin_vel_y", "yaw_rate"):
            lo_hi = tuple(float(v) for v in getattr(self, name))
            if len(lo_hi) != 2 or not lo_hi[0] <= lo_hi[1]:
                raise ValueError(f"CommandRanges.{name} must be (low, high) with low <= high, got {lo_hi}")
            setattr(self, name, lo_hi)

    @classmethod
    def from_command_config(cls, commands) -> "CommandRanges":
        """From :class:`quadgen.sim.config.CommandConfig` (the training ranges)."""
        return cls(tuple(commands.lin_vel_x), tuple(commands.lin_vel_y), tuple(commands.yaw_rate))

    def axis(self, name: str) -> tuple[float, float]:
        return {"vx": self.lin_vel_x, "vy": self.lin_vel_y, "yaw_rate": self.yaw_rate}[name]


def _axis_values(lo: float, hi: float, n: int) -> Tensor:
    if n == 1:  # one point: the neutral value
        return torch.tensor([min(max(0.0, lo), hi)])
    return torch.linspace(lo, hi, n)


def sweep_commands(cfg: SweepConfig, ranges: CommandRanges) -> Tensor:
    """(M, 3) distinct commands (vx, vy, yaw rate) of the sweep, each inside ``ranges``."""
    neutral = torch.tensor([min(max(0.0, lo), hi) for lo, hi in (ranges.axis(a) for a in AXES)])
    values = {a: _axis_values(*ranges.axis(a), cfg.points(a)) for a in cfg.axes}
    if cfg.grid:
        mesh = torch.meshgrid(*[values[a] for a in cfg.axes], indexing="ij")
        cmds = neutral.repeat(mesh[0].numel(), 1)
        for a, m in zip(cfg.axes, mesh):
            cmds[:, AXES.index(a)] = m.reshape(-1)
    else:
        blocks = []
        for a in cfg.axes:
            block = neutral.repeat(values[a].numel(), 1)
            block[:, AXES.index(a)] = values[a]
            blocks.append(block)
        cmds = torch.cat(blocks)
    return torch.unique(cmds, dim=0, sorted=True)


def episode_commands(cfg: SweepConfig, ranges: CommandRanges) -> Tensor:
    """(M * K, 3): every sweep command repeated ``episodes_per_command`` times (episode-major)."""
    return sweep_commands(cfg, ranges).repeat_interleave(cfg.episodes_per_command, dim=0)
