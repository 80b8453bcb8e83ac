"""Torch-free config dataclasses of the metrics package, so that the profile schema
(:mod:`quadgen.stages.config`) loads without torch.

* :class:`InbetweenBenchmarkConfig`: the in-between benchmark (:mod:`quadgen.metrics.inbetween` runs it
  and re-exports it).
* :class:`StatisticsConfig`: the statistics that decide the AMP claim (issue 22), intervals over policy
  seeds and threshold searches; built from a mapping with
  ``quadgen.utils.schema.build_component(StatisticsConfig, values, "report.statistics")``, which checks the
  ranges given in the field types. Its interval part, :class:`IntervalConfig`, is the profile's
  ``policy_eval.statistics``. ``__post_init__`` checks them again, with the cross-field rules, so a
  config made directly in code is held to the same rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import Field

from quadgen.utils.schema import NonNegativeInt, OpenFraction, PositiveInt

__all__ = ["InbetweenBenchmarkConfig", "StatisticsConfig", "IntervalConfig", "MIN_TRIALS_PER_LEVEL"]


@dataclass
class InbetweenBenchmarkConfig:
    lengths: tuple[PositiveInt, ...] = (10, 20, 40)
    context_frames: PositiveInt = 10
    split: str = "test"
    gaits: tuple[str, ...] | None = None  # None: every gait of the dataset
    stride: PositiveInt = 5  # frames between the starts of consecutive test windows
    max_sequences: PositiveInt = 512  # per (gait, length); evenly spaced subset beyond that
    foot_height_threshold: float = 0.03
    joint_limit_tolerance: float = 1e-6
    batch_size: PositiveInt = 512
    #: False: windows of augmented (synthetic) frames are left out of the test numbers
    include_synthetic: bool = False
    #: bootstrap resamples of the test windows for the confidence intervals (0: none)
    bootstrap: NonNegativeInt = 1000
    bootstrap_seed: int = 0
    #: style accuracy: label the generated frames with the project's gait labeller
    style_accuracy: bool = True


#: fewest trials per tested level of a threshold search (issue 22: ">= 20 trials")
MIN_TRIALS_PER_LEVEL = 20


@dataclass(frozen=True)
class IntervalConfig:
    """The part of :class:`StatisticsConfig` that the arm verdicts read (``policy_eval.statistics``):
    the error rate, the power of the stated minimum detectable difference, and the interval method.
    The threshold searches have their own settings (``policy_eval.stability``)."""

    alpha: OpenFraction = 0.05
    power: OpenFraction = 0.8
    interval: Literal["welch", "bootstrap"] = "welch"
    bootstrap_interval: Literal["percentile", "bca"] = "percentile"
    bootstrap_resamples: Annotated[int, Field(ge=100, le=1_000_000)] = 10_000
    seed: int = 0

    def statistics(self) -> "StatisticsConfig":
        """These settings as a :class:`StatisticsConfig` (which checks them), the searches' at their defaults."""
        return StatisticsConfig(alpha=self.alpha, power=self.power, interval=self.interval,
                                bootstrap_interval=self.bootstrap_interval,
                                bootstrap_resamples=self.bootstrap_resamples, seed=self.seed)


@dataclass(frozen=True)
class StatisticsConfig(IntervalConfig):
    """How arm differences, their intervals and stability thresholds are computed.

    Intervals (:mod:`quadgen.metrics.intervals`): ``alpha`` is the two-sided error rate of every
    interval and test (0.05: 95 % intervals) and the family-wise rate Holm's correction keeps;
    ``power`` is the power at which the minimum detectable effect is stated; ``interval`` picks
    the interval and p-value a verdict is read from (``welch``: Welch's t; ``bootstrap``: the
    seed-level bootstrap, ``bootstrap_interval`` percentile or BCa, ``bootstrap_resamples``
    resamples drawn from a generator seeded with ``seed``).

    Threshold searches (:mod:`quadgen.metrics.thresholds`): ``search`` is ``ladder`` (every
    level of ``ladder_levels`` from the easiest up, until one fails) or ``bisection``
    (``bisection_steps`` halvings of the bracket ``ladder_levels[0]``..``ladder_levels[-1]``);
    each tested level gets ``trials_per_level`` trials and passes with a success rate of at
    least ``success_target``. ``seed`` seeds the trials' generator too.
    """

    search: Literal["ladder", "bisection"] = "bisection"
    ladder_levels: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)
    bisection_steps: Annotated[int, Field(ge=1, le=30)] = 6
    trials_per_level: Annotated[int, Field(ge=MIN_TRIALS_PER_LEVEL, le=100_000)] = 20
    success_target: OpenFraction = 0.5

    def __post_init__(self) -> None:
        for name in ("alpha", "power", "success_target"):
            value = getattr(self, name)
            if not 0.0 < value < 1.0:
                raise ValueError(f"{name} must be in (0, 1), got {value}")
        if self.interval not in ("welch", "bootstrap"):
            raise ValueError(f"interval must be 'welch' or 'bootstrap', got {self.interval!r}")
        if self.bootstrap_interval not in ("percentile", "bca"):
            raise ValueError(f"bootstrap_interval must be 'percentile' or 'bca', got {self.bootstrap_interval!r}")
        if not 100 <= self.bootstrap_resamples <= 1_000_000:
            raise ValueError(f"bootstrap_resamples must be in [100, 1000000], got {self.bootstrap_resamples}")
        if self.search not in ("ladder", "bisection"):
            raise ValueError(f"search must be 'ladder' or 'bisection', got {self.search!r}")
        levels = tuple(float(v) for v in self.ladder_levels)
        object.__setattr__(self, "ladder_levels", levels)  # a list given in code becomes the tuple the type says
        if len(levels) < 2 or not all(math.isfinite(v) for v in levels) \
                or any(b <= a for a, b in zip(levels, levels[1:])):
            raise ValueError(f"ladder_levels must be two or more finite levels, strictly increasing, got {levels}")
        if not 1 <= self.bisection_steps <= 30:
            raise ValueError(f"bisection_steps must be in [1, 30], got {self.bisection_steps}")
        if not MIN_TRIALS_PER_LEVEL <= self.trials_per_level <= 100_000:
            raise ValueError(f"trials_per_level must be in [{MIN_TRIALS_PER_LEVEL}, 100000], "
                             f"got {self.trials_per_level}")

