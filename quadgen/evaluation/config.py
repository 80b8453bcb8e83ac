"""The policy evaluation's config dataclasses: the command sweep and the claims experiments.

Torch-free, so that the profile schema (:mod:`quadgen.stages.config`) loads without torch;
:mod:`quadgen.evaluation.sweep` and :mod:`quadgen.evaluation.claims` run them and re-export them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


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
class EpisodeConfig:
    """How every evaluation episode starts and which world it walks in (issue 22: distinct episodes).

    Each episode draws, from its run's generator (seeded per policy seed, simulator and experiment),
    its start: a heading uniform in [-pi, pi) (``random_yaw``), joint angles off the default pose by
    up to ``joint_pos_noise`` rad (None: the training value), and with probability
    ``reference_fraction`` a state of the gait's test clips instead of the standing pose; and its
    world: friction, added trunk mass and PD gains from the training ranges (``randomization:
    training``), from the ranges declared here (``declared``) or not at all (``off``). The
    training's random pushes are never on: pushes are the stability experiment's own.
    """

    random_yaw: bool = True
    joint_pos_noise: float | None = None
    reference_fraction: float = 0.5
    randomization: Literal["training", "declared", "off"] = "training"
    friction_range: tuple[float, float] = (0.5, 1.25)
    added_base_mass_range: tuple[float, float] = (-1.0, 1.0)  # kg
    kp_scale_range: tuple[float, float] = (0.9, 1.1)
    kd_scale_range: tuple[float, float] = (0.9, 1.1)

    def __post_init__(self) -> None:
        if self.joint_pos_noise is not None and not 0.0 <= self.joint_pos_noise <= 0.5:
            raise ValueError(f"episodes.joint_pos_noise must be in [0, 0.5] rad, got {self.joint_pos_noise}")
        if not 0.0 <= self.reference_fraction <= 1.0:
            raise ValueError(f"episodes.reference_fraction must be in [0, 1], got {self.reference_fraction}")
        if self.randomization not in ("training", "declared", "off"):
            raise ValueError(f"episodes.randomization must be training, declared or off, got {self.randomization!r}")
        for name in ("friction_range", "added_base_mass_range", "kp_scale_range", "kd_scale_range"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not lo <= hi or (name != "added_base_mass_range" and not lo > 0):
                raise ValueError(f"episodes.{name} must be (low, high) with low <= high"
                                 f"{'' if name == 'added_base_mass_range' else ' and low > 0'}, got {(lo, hi)}")
            setattr(self, name, (lo, hi))

    @classmethod
    def fixed(cls) -> "EpisodeConfig":
        """Every episode alike: facing +x from the standing pose, no noise, no randomisation (tests, benchmarks)."""
        return cls(random_yaw=False, joint_pos_noise=0.0, reference_fraction=0.0, randomization="off")


@dataclass
class ClaimsConfig:
    enabled: bool = True
    #: Forward speeds of the tracking table (at least 3, evenly over the gait's training vx range).
    tracking_commands: int = 3
    #: Fraction of the range kept off each end (the range's ends are the 10-90 % data speeds widened).
    tracking_inset: float = 0.1
    #: Episodes (robots, each its own start and world) per tracking command.
    episodes: int = 10
    seconds: float = 10.0
    #: Metrics skip the first settle_s seconds (getting from the start into the gait).
    settle_s: float = 2.0

    def __post_init__(self) -> None:
        if self.tracking_commands < 3:
            raise ValueError(f"claims.tracking_commands must be >= 3 (a slope and a middle), got {self.tracking_commands}")
        if not 0.0 <= self.tracking_inset < 0.5:
            raise ValueError(f"claims.tracking_inset must be in [0, 0.5), got {self.tracking_inset}")
        if self.episodes < 1 or not self.seconds > 0 or not 0 <= self.settle_s < self.seconds:
            raise ValueError("claims: episodes >= 1, seconds > 0 and 0 <= settle_s < seconds are required")


#: The stability searches: name, unit, and whether a higher level is harder.
PERTURBATIONS: dict[str, tuple[str, bool]] = {"push": ("m/s", True), "friction": ("-", False),
                                              "payload": ("kg", True)}


@dataclass
class StabilityConfig:
    """Stability as thresholds (issue 22), each found by a search (:func:`quadgen.metrics.thresholds.find_threshold`).

    Per policy, at the middle tracking command: the largest lateral push (a trunk velocity change,
    m/s, sideways in the robot's heading frame, at ``push_at_s``) it survives, the lowest ground
    friction it walks on and the heaviest payload (kg on the trunk) it carries. A trial (one robot,
    its own start and world as :class:`EpisodeConfig` says, the searched quantity fixed at the level)
    succeeds when it is back in its gait at the end (:func:`quadgen.metrics.locomotion.back_in_gait`:
    no fall, trunk above ``min_height`` and footfall similarity to the policy's own unperturbed gait
    at least ``min_gait_similarity`` over the last ``judge_window_s``), whatever its speed. A level
    passes at a success rate of ``success_target``; the search (``search``: the bracket's ends, then
    ``bisection_steps`` halvings; or ``ladder``: ``ladder_points`` evenly spaced levels) runs
    ``trials_per_level`` trials per tested level, as one batch of robots.
    """

    enabled: bool = True
    push_range: tuple[float, float] = (0.0, 3.0)  # m/s
    friction_range: tuple[float, float] = (0.05, 1.0)
    payload_range: tuple[float, float] = (0.0, 20.0)  # kg
    search: Literal["bisection", "ladder"] = "bisection"
    bisection_steps: int = 4
    ladder_points: int = 6
    trials_per_level: int = 20
    success_target: float = 0.8
    seconds: float = 6.0
    push_at_s: float = 2.0
    judge_window_s: float = 2.0
    min_height: float = 0.25  # m
    min_gait_similarity: float = 0.6

    def __post_init__(self) -> None:
        for name in ("push_range", "friction_range", "payload_range"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not (0.0 <= lo < hi) or (name == "friction_range" and lo <= 0.0):
                raise ValueError(f"stability.{name} must be (low, high) with 0 <= low < high "
                                 f"(friction: low > 0), got {(lo, hi)}")
            setattr(self, name, (lo, hi))
        if self.search not in ("bisection", "ladder"):
            raise ValueError(f"stability.search must be bisection or ladder, got {self.search!r}")
        if not 1 <= self.bisection_steps <= 12 or not 2 <= self.ladder_points <= 50:
            raise ValueError("stability: bisection_steps must be in [1, 12] and ladder_points in [2, 50]")
        if not 20 <= self.trials_per_level <= 1000:
            raise ValueError(f"stability.trials_per_level must be in [20, 1000] (issue 22), got {self.trials_per_level}")
        if not 0.0 < self.success_target < 1.0:
            raise ValueError(f"stability.success_target must be in (0, 1), got {self.success_target}")
        if not (0.0 <= self.push_at_s and self.push_at_s + self.judge_window_s <= self.seconds
                and self.judge_window_s > 0):
            raise ValueError("stability: need judge_window_s > 0 and push_at_s + judge_window_s <= seconds")
        if not 0.0 < self.min_height or not 0.0 <= self.min_gait_similarity <= 1.0:
            raise ValueError("stability: min_height must be > 0 and min_gait_similarity in [0, 1]")

    def levels(self, name: str) -> tuple[float, ...]:
        """The bracket (bisection) or the ladder of perturbation ``name``, increasing."""
        lo, hi = getattr(self, f"{name}_range")
        if self.search == "bisection":
            return (lo, hi)
        return tuple(lo + (hi - lo) * i / (self.ladder_points - 1) for i in range(self.ladder_points))
