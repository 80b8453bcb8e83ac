"""The generator's training configs: the shared trainer, the example cuts, and the whole generator.

Torch-free, so that the profile schema (:mod:`quadgen.stages.config`) loads without torch:
:class:`TrainerConfig` (:mod:`quadgen.training.trainer` runs it), :class:`SequenceConfig`
(:mod:`quadgen.training.sequences` cuts the examples), :class:`GeneratorConfig` (the four trainings of
:mod:`quadgen.training.generator`), and :func:`config_from_dict`, which rebuilds a method's config
from its JSON. The torch modules re-export what they use; the device a config names becomes a
``torch.device`` in :func:`quadgen.training.runtime.torch_device`.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Literal, Mapping

from quadgen.models.config import CMoEConfig, PAEConfig, PhasePredictorConfig, SamplerConfig
from quadgen.models.state_layout import STATE_DIM
from quadgen.utils.schema import (
    Device,
    DropoutRate,
    NonNegativeFloat,
    NonNegativeInt,
    PositiveFloat,
    PositiveInt,
)


def config_json(x: Any, leaf: Callable[[Any], Any] = lambda value: value) -> Any:
    """A config's ``asdict`` as JSON values: tuples become lists, paths strings, every other leaf ``leaf(x)``
    (a config holds no tensors; :func:`quadgen.training.documents.jsonable` passes the one that lists them)."""
    if isinstance(x, dict):
        return {str(k): config_json(v, leaf) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [config_json(v, leaf) for v in x]
    if isinstance(x, Path):
        return str(x)
    return leaf(x)


def config_from_dict(cls, d: Mapping[str, Any], sub: Mapping[str, type]):
    """``cls(**d)`` with the nested mappings of ``sub`` (key -> dataclass) built; unknown keys raise ``TypeError``."""
    d = dict(d)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise TypeError(f"{cls.__name__}: unknown keys {unknown}")
    for key, klass in sub.items():
        if key in d and isinstance(d[key], Mapping):
            d[key] = _build_dataclass(klass, d[key], key)
    return cls(**d)


def _build_dataclass(klass, values: Mapping[str, Any], where: str):
    fields = {f.name: f for f in dataclasses.fields(klass)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise TypeError(f"GeneratorConfig.{where}: unknown keys {unknown}")
    out = {}
    for k, v in values.items():
        if isinstance(v, list) and isinstance(fields[k].default, tuple):
            v = tuple(v)
        out[k] = v
    return klass(**out)


@dataclass
class TrainerConfig:
    steps: PositiveInt = 1000
    batch_size: PositiveInt = 32
    lr: PositiveFloat = 1e-3
    min_lr: NonNegativeFloat = 1e-5
    weight_decay: NonNegativeFloat = 0.0
    optimizer: Literal["adam", "adamw"] = "adam"
    betas: tuple[float, float] = (0.9, 0.999)
    amsgrad: bool = False
    #: constant | linear (to min_lr) | cosine (to min_lr) | cosine_restarts (SGDR: period, then x2)
    schedule: Literal["constant", "linear", "cosine", "cosine_restarts"] = "cosine"
    restart_period: PositiveInt = 100
    warmup_steps: NonNegativeInt = 0
    grad_clip: NonNegativeFloat = 1.0
    checkpoint_every: PositiveInt = 100
    log_every: PositiveInt = 10
    explode_factor: float = 1.0e4
    seed: int = 0

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        if not (self.lr > 0):
            raise ValueError(f"lr must be positive, got {self.lr}")
        self.betas = tuple(self.betas)  # type: ignore[assignment]


@dataclass
class SequenceConfig:
    """How examples are cut from the segments (the PAE window is :attr:`PAEConfig.window`)."""

    #: PAE windows centred on every frame, the segment ends padded by repeating the end
    #: frames (as :meth:`PAE.sequence_manifold` does at inference). False: only windows
    #: that fit inside a segment (segments shorter than the window are skipped).
    pae_pad_edges: bool = True
    crop_frames: PositiveInt = 25  # CMoE autoregressive crops (RSMT)
    context_frames: PositiveInt = 10  # sampler context (RSMT)
    transition_min: PositiveInt = 20  # sampler transition length: curriculum from min ...
    transition_max: PositiveInt = 40  # ... up to max (RSMT: 20 -> 40)
    #: fraction of the sampler's steps over which the longest length drawn grows from
    #: ``transition_min`` to ``transition_max``; each batch then draws its length
    #: uniformly in ``[transition_min, current max]``.
    curriculum_fraction: float = 0.5
    #: 0: sample starts in proportion to the frames; 1: every gait equally often.
    gait_balance: float = 1.0
    include_synthetic: bool = True

    def __post_init__(self) -> None:
        if self.crop_frames < 2:
            raise ValueError(f"SequenceConfig.crop_frames must be >= 2, got {self.crop_frames}")
        if self.context_frames < 1:
            raise ValueError(f"SequenceConfig.context_frames must be >= 1, got {self.context_frames}")
        if not (1 <= self.transition_min <= self.transition_max):
            raise ValueError(
                f"SequenceConfig: need 1 <= transition_min <= transition_max, got "
                f"{self.transition_min}, {self.transition_max}")
        if not (0.0 <= self.gait_balance <= 1.0):
            raise ValueError(f"SequenceConfig.gait_balance must be in [0, 1], got {self.gait_balance}")
        if not (0.0 <= self.curriculum_fraction <= 1.0):
            raise ValueError(f"SequenceConfig.curriculum_fraction must be in [0, 1], got {self.curriculum_fraction}")

    @property
    def sampler_max_frames(self) -> int:
        return self.context_frames + self.transition_max

    @property
    def sampler_min_frames(self) -> int:
        return self.context_frames + self.transition_min


DEFAULT_CMOE_WEIGHTS = {"kl": 0.001, "foot": 0.1, "pos": 1.0, "rot": 1.0, "ori": 1.0, "root_pos": 1.0,
                        "joint_limit": 1.0, "stance": 0.0, "contact": 0.0, "contact_consistency": 0.0}


DEFAULT_SAMPLER_WEIGHTS = {"pos": 1.0, "rot": 1.0, "ori": 1.0, "root_pos": 1.0, "last_frame_pos": 1.0,
                           "last_frame": 1.0, "phase": 1.0, "amplitude": 0.1, "frequency": 0.1, "foot": 0.1,
                           "joint_limit": 1.0, "stance": 0.0}


@dataclass
class ContactLossConfig:
    """Settings of the contact and joint-limit terms of :mod:`quadgen.training.generator` (our additions)."""

    #: a ground-truth toe is in contact when its contact point is below ``foot_height_threshold`` and
    #: it moves slower than this (m/s, horizontal)
    speed_threshold: PositiveFloat = 0.3
    #: the joint-limit term acts beyond the limits shrunk by this margin (rad); 0: the limits themselves
    joint_limit_margin: NonNegativeFloat = 0.0
    #: 2: squared excess (the paper's); 1: linear excess, whose push does not vanish at the bound
    joint_limit_power: Literal[1, 2] = 2

    def __post_init__(self) -> None:
        if not 0.0 < self.speed_threshold <= 5.0:
            raise ValueError(f"contacts.speed_threshold must be in (0, 5] m/s, got {self.speed_threshold}")
        if not 0.0 <= self.joint_limit_margin <= 0.2:
            raise ValueError(f"contacts.joint_limit_margin must be in [0, 0.2] rad, got {self.joint_limit_margin}")
        if self.joint_limit_power not in (1, 2):
            raise ValueError(f"contacts.joint_limit_power must be 1 or 2, got {self.joint_limit_power}")


def check_loss_weights(name: str, weights: Mapping[str, float], known: Mapping[str, float]) -> None:
    """Every weight is a known term's and a finite number >= 0 (one line naming the bad one otherwise)."""
    for key, w in weights.items():
        if key not in known:
            raise ValueError(f"{name}: unknown loss term {key!r}; known: {sorted(known)}")
        if not (isinstance(w, (int, float)) and 0.0 <= float(w) < float("inf")):
            raise ValueError(f"{name}.{key} must be a finite number >= 0, got {w!r}")


DEFAULT_PREDICTOR_WEIGHTS = {"phase": 1.0, "frequency": 0.1}


@dataclass
class GeneratorConfig:
    """Everything the four trainings need. Derived fields are synced by :meth:`resolved`."""

    profile: str = "custom"
    pae: PAEConfig = field(default_factory=PAEConfig)
    cmoe: CMoEConfig = field(default_factory=CMoEConfig)
    sampler: SamplerConfig = field(default_factory=SamplerConfig)
    phase_predictor: PhasePredictorConfig = field(default_factory=PhasePredictorConfig)
    pae_train: TrainerConfig = field(default_factory=TrainerConfig)
    cmoe_train: TrainerConfig = field(default_factory=TrainerConfig)
    sampler_train: TrainerConfig = field(default_factory=TrainerConfig)
    phase_predictor_train: TrainerConfig = field(default_factory=TrainerConfig)
    sequences: SequenceConfig = field(default_factory=SequenceConfig)
    cmoe_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CMOE_WEIGHTS))
    sampler_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_SAMPLER_WEIGHTS))
    phase_predictor_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_PREDICTOR_WEIGHTS))
    #: contact labels and the joint-limit term's shape (the weights are ``stance``, ``contact``,
    #: ``contact_consistency`` and ``joint_limit`` in the two dicts above)
    contacts: ContactLossConfig = field(default_factory=ContactLossConfig)
    #: L_foot counts a foot's horizontal speed while its contact point is below this height (m), delta in the paper.
    foot_height_threshold: PositiveFloat = 0.03
    #: distance of the sampler's state/position terms: RSMT uses L1.
    sampler_distance: Literal["l1", "l2"] = "l1"
    #: phase predictor input = state (+ one-hot of the style when True).
    phase_predictor_style_input: bool = True
    #: training: replace the predictor's style one-hot by "unspecified" (zeros) with this probability.
    phase_predictor_style_dropout: DropoutRate = 0.1
    #: "cpu", "cuda", "cuda:N", "auto" (cuda when available).
    device: Device = "cpu"
    #: torch CPU threads while training (None: leave torch's setting); restored afterwards.
    threads: int | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        # a profile gives only the weights it changes; the rest keep their defaults
        self.cmoe_loss_weights = {**DEFAULT_CMOE_WEIGHTS, **self.cmoe_loss_weights}
        self.sampler_loss_weights = {**DEFAULT_SAMPLER_WEIGHTS, **self.sampler_loss_weights}
        check_loss_weights("generator.cmoe_loss_weights", self.cmoe_loss_weights, DEFAULT_CMOE_WEIGHTS)
        check_loss_weights("generator.sampler_loss_weights", self.sampler_loss_weights, DEFAULT_SAMPLER_WEIGHTS)
        if self.cmoe_loss_weights["contact"] + self.cmoe_loss_weights["contact_consistency"] > 0 \
                and not self.cmoe.contact_head:
            raise ValueError("generator.cmoe_loss_weights: contact / contact_consistency weights need "
                             "generator.cmoe.contact_head: true")

    # ---------------------------------------------------------------- derived
    def resolved(self, fps: float, gaits: tuple[str, ...] | list[str]) -> "GeneratorConfig":
        """A copy whose shared fields agree: phase channels, latent size, fps / dt, styles, predictor input."""
        c = copy.deepcopy(self)
        n_ph = c.pae.phase_channels
        c.pae.fps = float(fps)
        c.cmoe.phase_dim = 2 * n_ph
        c.sampler.phase_channels = n_ph
        c.sampler.latent_dim = c.cmoe.latent_dim
        c.sampler.dt = 1.0 / float(fps)
        c.sampler.style_names = tuple(gaits)
        c.phase_predictor.phase_channels = n_ph
        c.phase_predictor.input_dim = STATE_DIM + (len(gaits) if c.phase_predictor_style_input else 0)
        return c

    def to_dict(self) -> dict[str, Any]:
        return config_json(asdict(self))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "GeneratorConfig":
        """Inverse of :meth:`to_dict` (unknown keys raise ``TypeError`` naming them)."""
        sub = {"pae": PAEConfig, "cmoe": CMoEConfig, "sampler": SamplerConfig, "phase_predictor": PhasePredictorConfig,
               "pae_train": TrainerConfig, "cmoe_train": TrainerConfig, "sampler_train": TrainerConfig,
               "phase_predictor_train": TrainerConfig, "sequences": SequenceConfig, "contacts": ContactLossConfig}
        return config_from_dict(cls, d, sub)
