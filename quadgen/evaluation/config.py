"""The policy evaluation's config dataclasses: the command sweep and the claims experiments.

Torch-free, so that the profile schema (:mod:`quadgen.stages.config`) loads without torch;
:mod:`quadgen.evaluation.sweep` and :mod:`quadgen.evaluation.claims` run them and re-export them.
"""

from __future__ import annotations

from dataclasses import dataclass


AXES = ("vx", "vy", "yaw_rate")


@dataclass
class SweepConfig:
    #: Axes that vary; the others stay at their neutral value.
    axes: tuple[str, ...] = ("vx", "vy", "yaw_rate")
    vx_points: int = 5
    vy_points: int = 3
    yaw_points: int = 3
    #: False: one axis at a time; True: every combination of the axes' points.
    grid: bool = False
    #: Episodes (parallel robots) per command.
    episodes_per_command: int = 2
    #: Length of every episode (s).
    seconds: float = 10.0
    #: Tracking and gait metrics ignore the first settle_s seconds.
    settle_s: float = 2.0
    seed: int = 0
    #: At most this many robots are simulated at once; bigger sweeps run in chunks.
    max_envs: int = 64

    def __post_init__(self) -> None:
        self.axes = tuple(self.axes)
        bad = [a for a in self.axes if a not in AXES]
        if bad or not self.axes:
            raise ValueError(f"SweepConfig.axes: {bad or 'empty'}; choose from {AXES}")
        for name in ("vx_points", "vy_points", "yaw_points", "episodes_per_command", "max_envs"):
            if getattr(self, name) < 1:
                raise ValueError(f"SweepConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not self.seconds > 0 or self.settle_s < 0:
            raise ValueError(f"SweepConfig: seconds must be > 0 and settle_s >= 0, got {self.seconds}, {self.settle_s}")

    def points(self, axis: str) -> int:
        return {"vx": self.vx_points, "vy": self.vy_points, "yaw_rate": self.yaw_points}[axis]


@dataclass
class ClaimsConfig:
    enabled: bool = True
    #: Forward speeds of the tracking table (at least 3, evenly over the gait's training vx range).
    tracking_commands: int = 3
    #: Fraction of the range kept off each end (the range's ends are the 10-90 % data speeds widened).
    tracking_inset: float = 0.1
    episodes: int = 2
    seconds: float = 20.0
    #: Metrics skip the first settle_s seconds (getting from standing into the gait).
    settle_s: float = 2.0
    #: Pushes: every push_interval_s from push_first_s, a lateral trunk velocity change of push_delta_v.
    push_first_s: float = 4.0
    push_interval_s: float = 4.0
    push_delta_v: float = 0.5  # m/s
    #: A push is recovered when within recovery_window_s the robot is alive and its vx is within
    #: recovery_tolerance of the command.
    recovery_window_s: float = 2.0
    recovery_tolerance: float = 0.25  # m/s
    frictions: tuple[float, ...] = (0.4, 0.8, 1.2)
    payload_kg: float = 5.0

    def __post_init__(self) -> None:
        self.frictions = tuple(float(f) for f in self.frictions)
        if self.tracking_commands < 3:
            raise ValueError(f"claims.tracking_commands must be >= 3 (a slope and a middle), got {self.tracking_commands}")
        if not 0.0 <= self.tracking_inset < 0.5:
            raise ValueError(f"claims.tracking_inset must be in [0, 0.5), got {self.tracking_inset}")
        if self.episodes < 1 or not self.seconds > 0 or self.settle_s < 0:
            raise ValueError("claims: episodes >= 1, seconds > 0 and settle_s >= 0 are required")
        if not (self.push_interval_s > 0 and self.push_first_s >= 0 and self.recovery_window_s > 0):
            raise ValueError("claims: push_interval_s and recovery_window_s must be > 0, push_first_s >= 0")
        if any(not f > 0 for f in self.frictions) or self.payload_kg < 0:
            raise ValueError("claims: frictions must be positive and payload_kg >= 0")
