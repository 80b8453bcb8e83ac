"""RSMT's config: its recipe (:class:`RSMTConfig`) and the generator budget it copies (:func:`rsmt_from_generator`).

Torch-free, so that the profile schema (:mod:`quadgen.stages.config`) loads without torch;
:mod:`quadgen.baselines.rsmt` trains it and re-exports both. The PAE input size that depends on the
robot is set by :func:`quadgen.baselines.rsmt.rsmt_for_robot`.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import asdict, dataclass, field
from typing import Any, Mapping

from quadgen.models.config import CMoEConfig, PAEConfig, SamplerConfig
from quadgen.training.config import GeneratorConfig, SequenceConfig, TrainerConfig, config_from_dict, config_json
from quadgen.utils.mapping import deep_merge


NETWORKS = ("pae", "cmoe", "sampler")


#: RSMT manifold CVAE: MSE(pos) + MSE(rot 6D) + 0.001 KL + 0.1 foot contact.
DEFAULT_CMOE_WEIGHTS = {"pos": 1.0, "rot": 1.0, "kl": 0.001, "foot": 0.1}


#: RSMT sampler (weights of RSMT's TransitionNet training: glb_pos 1, glb_rot 1, lst_pos 1,
#: lst_rot 0.5, phase / A / F 0.5, foot velocity 0.01).
DEFAULT_SAMPLER_WEIGHTS = {"pos": 1.0, "rot": 1.0, "last_frame_pos": 1.0, "last_frame_rot": 0.5,
                           "phase": 0.5, "amplitude": 0.5, "frequency": 0.5, "foot": 0.01}


@dataclass
class RSMTConfig:
    """What the three RSMT trainings need. ``pae.input_channels = 0`` means 3 x links of the robot."""

    profile: str = "custom"
    pae: PAEConfig = field(default_factory=lambda: PAEConfig(input_channels=0, phase_channels=10, window=61))
    cmoe: CMoEConfig = field(default_factory=lambda: CMoEConfig(phase_dim=20))
    sampler: SamplerConfig = field(default_factory=lambda: SamplerConfig(phase_channels=10, style_names=(),
                                                                         target_correction="none"))
    pae_train: TrainerConfig = field(default_factory=TrainerConfig)
    cmoe_train: TrainerConfig = field(default_factory=TrainerConfig)
    sampler_train: TrainerConfig = field(default_factory=TrainerConfig)
    sequences: SequenceConfig = field(default_factory=SequenceConfig)
    cmoe_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CMOE_WEIGHTS))
    sampler_loss_weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_SAMPLER_WEIGHTS))
    #: the foot term counts a foot's speed while its contact point is below this height (m).
    foot_height_threshold: float = 0.03
    #: sampler positions are divided by this (m) before the L1 (RSMT: mean bone length);
    #: None: the robot's mean link length (:func:`mean_link_length`).
    position_scale: float | None = None
    device: str = "cpu"
    threads: int | None = None
    progress: bool = True

    # ---------------------------------------------------------------- derived
    def resolved(self, fps: float, gaits=()) -> "RSMTConfig":
        """A copy whose shared fields agree (phase channels, latent size, fps / dt); never any style."""
        c = copy.deepcopy(self)
        n_ph = c.pae.phase_channels
        c.pae.fps = float(fps)
        c.cmoe.phase_dim = 2 * n_ph
        c.sampler.phase_channels = n_ph
        c.sampler.latent_dim = c.cmoe.latent_dim
        c.sampler.dt = 1.0 / float(fps)
        c.sampler.style_names = ()
        c.sampler.style_dropout = 0.0
        return c

    def budget(self) -> dict[str, dict[str, int]]:
        """Steps and batch of each network (compared with the generator's in the tests)."""
        return {n: {"steps": getattr(self, f"{n}_train").steps, "batch_size": getattr(self, f"{n}_train").batch_size}
                for n in NETWORKS}

    def to_dict(self) -> dict[str, Any]:
        return config_json(asdict(self))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "RSMTConfig":
        sub = {"pae": PAEConfig, "cmoe": CMoEConfig, "sampler": SamplerConfig, "pae_train": TrainerConfig,
               "cmoe_train": TrainerConfig, "sampler_train": TrainerConfig, "sequences": SequenceConfig}
        return config_from_dict(cls, d, sub)


def rsmt_from_generator(g: GeneratorConfig, recipe: Mapping[str, Any] | None = None) -> RSMTConfig:
    """RSMT with the training budget of the generator config ``g``, then ``recipe`` merged on.

    Copied from ``g``: the three trainer configs (steps, batch, learning rate,
    schedule, seed), the CMoE and sampler network sizes, the sequence settings
    (context frames and transition range: RSMT trains ours' range, issue 23),
    PAE window, foot threshold, device and threads. RSMT's own: no style and no
    output correction (``target_correction: none``; a ``recipe`` may set it, as
    Table I's ``rsmt_corrected`` arm does). ``recipe`` (a nested mapping of
    :class:`RSMTConfig` keys, a profile's ``rsmt:`` section) gives the rest of
    RSMT's recipe: its 10 phase channels and keypoint-velocity PAE input.
    """
    defaults = RSMTConfig()
    cfg = RSMTConfig(
        profile=g.profile,
        pae=dataclasses.replace(defaults.pae, window=g.pae.window, fps=g.pae.fps, center_windows=g.pae.center_windows),
        cmoe=copy.deepcopy(g.cmoe),
        sampler=dataclasses.replace(copy.deepcopy(g.sampler), style_names=(), style_dropout=0.0,
                                    target_correction="none"),  # RSMT has no output correction (a recipe may add it)
        pae_train=copy.deepcopy(g.pae_train),
        cmoe_train=copy.deepcopy(g.cmoe_train),
        sampler_train=copy.deepcopy(g.sampler_train),
        sequences=copy.deepcopy(g.sequences),
        foot_height_threshold=g.foot_height_threshold,
        device=g.device,
        threads=g.threads,
        progress=g.progress,
    )
    if recipe:
        cfg = RSMTConfig.from_dict(deep_merge(cfg.to_dict(), recipe))
    return cfg
