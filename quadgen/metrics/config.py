"""The in-between benchmark's config dataclass (:mod:`quadgen.metrics.inbetween` runs it and re-exports it).

Torch-free, so that the profile schema (:mod:`quadgen.stages.config`) loads without torch.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadgen.utils.schema import NonNegativeInt, PositiveInt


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
