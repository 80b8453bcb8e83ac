"""Why an episode ends, one named function per reason: ``term(state, cfg) -> (N,) bool``.

``time_out`` is kept apart from the failure terms: a time-out is not a
terminal state, and PPO bootstraps the value there (rsl_rl reads
``extras["time_outs"]``).
"""

from __future__ import annotations

import math
from typing import Callable

from torch import Tensor

from quadgen.sim.config import TerminationConfig
from quadgen.sim.state import RobotState

TerminationTerm = Callable[[RobotState, TerminationConfig], Tensor]


def body_contact(state: RobotState, cfg: TerminationConfig) -> Tensor:
    """Trunk (or another configured body part) touching the ground."""
    return state.body_contact


def tilt(state: RobotState, cfg: TerminationConfig) -> Tensor:
    """Trunk z axis more than ``max_tilt_rad`` from the vertical: gravity's
    trunk-frame z component is -cos(tilt)."""
    return state.projected_gravity[:, 2] > -math.cos(cfg.max_tilt_rad)


def base_height(state: RobotState, cfg: TerminationConfig) -> Tensor:
    return state.base_height < cfg.min_base_height


def time_out(episode_length: Tensor, max_episode_length: int) -> Tensor:
    return episode_length >= max_episode_length


def active_terms(cfg: TerminationConfig) -> dict[str, TerminationTerm]:
    terms: dict[str, TerminationTerm] = {"tilt": tilt, "base_height": base_height}
    if cfg.body_contact:
        terms["body_contact"] = body_contact
    return terms
