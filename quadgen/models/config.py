"""The config dataclasses of the generator's networks: PAE, CMoE decoder, sampler, phase predictor, foot lock.

Torch-free, so that the profile schema (:mod:`quadgen.stages.config`) loads without torch; each network's
module (:mod:`quadgen.models.pae`, ...) builds on its config and re-exports it. Value ranges are in the
field types (:mod:`quadgen.utils.schema`) and the ``__post_init__`` checks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from quadgen.models.state_layout import STATE_DIM, VELOCITY_DIM
from quadgen.utils.schema import DropoutRate, NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt
from quadgen.vocabulary import GAITS


@dataclass
class PAEConfig:
    input_channels: NonNegativeInt = 12  # joint angular velocities
    phase_channels: PositiveInt = 5  # I in the paper
    window: PositiveInt = 61  # frames (2 s at 30 fps)
    fps: PositiveFloat = 30.0
    hidden_channels: int | None = None  # default input_channels // 3
    center_windows: bool = True  # subtract each window's per-channel mean
    fft_eps: float = 1e-12


@dataclass
class CMoEConfig:
    state_dim: int = STATE_DIM
    velocity_dim: int = VELOCITY_DIM
    phase_dim: int = 10  # 2 x phase channels (the phase vector)
    latent_dim: PositiveInt = 32
    num_experts: PositiveInt = 8
    encoder_hidden: tuple[PositiveInt, ...] = (512, 512, 512)
    gate_hidden: tuple[PositiveInt, ...] = (128, 128)
    expert_hidden: tuple[PositiveInt, ...] = (512, 512)
    gate_uses_latent: bool = True  # RSMT: gate input = phase + z
    latent_every_layer: bool = True
    #: start the experts' output layer at zero, so the untrained decoder predicts the mean
    #: delta: its autoregressive training rollouts then cannot blow up before the first step
    #: (wide random experts fed their own output overflow within ~20 frames).
    zero_init_output: bool = True
    #: our addition: a head predicting the four toes' contacts of s^{t+1} (logits), trained against
    #: contact labels and tied to the toes' heights and speeds (:mod:`quadgen.training.losses`)
    contact_head: bool = False
    contact_hidden: tuple[PositiveInt, ...] = (64,)


DEFAULT_STYLES = GAITS


TARGET_CORRECTIONS = ("none", "linear")


@dataclass
class SamplerConfig:
    state_dim: int = STATE_DIM
    velocity_dim: int = VELOCITY_DIM
    phase_channels: int = 5
    latent_dim: int = 32
    encoder_hidden: PositiveInt = 512
    embedding_dim: PositiveInt = 256
    lstm_hidden: PositiveInt = 1024
    decoder_hidden: tuple[PositiveInt, ...] = (512, 256)
    activation: str = "plu"  # "plu" (Harvey / RSMT) or "elu"
    target_noise_std: NonNegativeFloat = 0.5  # N(0, 0.5) on target/offset embeddings, training only
    noise_tta_near: float = 5.0  # noise scale ramps 0 -> 1 between these tta (frames)
    noise_tta_far: float = 30.0
    tta_basis: float = 10000.0
    max_tta: float | None = None  # clamp of the tta fed to the embedding (None: no clamp)
    phase_blend: float = 0.5  # weight of the advanced phase vs the predicted one
    dt: float = 1.0 / 30.0
    style_names: tuple[str, ...] = DEFAULT_STYLES  # empty: no style conditioning
    style_dim: PositiveInt = 16
    style_dropout: DropoutRate = 0.0  # training: replace the label by "unspecified" with this prob.
    #: "linear": the miss at the last frame is spread back over the transition (see
    #: :func:`quadgen.models.sampler.target_correction`), in training and at inference; "none": raw rollout (RSMT). The
    #: default is every profile's, so a bare config behaves like the generator a user gets; RSMT's
    #: own config pins "none" (docs/RSMT_DIFFERENCES.md, checked by tests/baselines/test_rsmt_differences.py).
    target_correction: str = "linear"

    def __post_init__(self) -> None:
        if self.target_correction not in TARGET_CORRECTIONS:
            raise ValueError(f"SamplerConfig.target_correction must be one of {TARGET_CORRECTIONS}, "
                             f"got {self.target_correction!r}")


@dataclass
class PhasePredictorConfig:
    input_dim: int = STATE_DIM  # features of the start frame
    phase_channels: int = 5  # PhaseDim
    sequence_length: PositiveInt = 16  # copies of the start frame
    channels: PositiveInt = 1024
    kernel_sizes: tuple[PositiveInt, ...] = (5, 3, 3)
    paddings: tuple[int, ...] = (2, 1, 1)
    dropout: DropoutRate = 0.4  # after every conv block but the last


@dataclass(frozen=True)
class FootLockConfig:
    """Which toes count as planted and how the lock lets go."""

    enabled: bool = False
    #: a toe is planted below this height (m) of its sphere's lowest point; the data's contact
    #: detector uses the same 3 cm (``quadgen.data.gait.ContactConfig.height_threshold``)
    height_threshold: float = 0.03
    #: frames over which a lifted toe blends from its anchor back to the generated path
    release_frames: int = 3
    #: the tether (m, horizontal): a stance anchor never lags the generated toe by more than this,
    #: so the legs stay within reach of their goals
    max_offset: float = 0.10
    #: a leg whose IK misses its toe goal by more than this (m) keeps its generated angles
    ik_tolerance: float = 0.01

    def __post_init__(self) -> None:
        if not 0.0 < self.height_threshold < 0.5:
            raise ValueError(f"foot_lock.height_threshold must be in (0, 0.5) m, got {self.height_threshold}")
        if not 0 <= self.release_frames <= 100:
            raise ValueError(f"foot_lock.release_frames must be in [0, 100], got {self.release_frames}")
        if not 0.0 < self.max_offset <= 1.0:
            raise ValueError(f"foot_lock.max_offset must be in (0, 1] m, got {self.max_offset}")
        if not 0.0 < self.ik_tolerance <= 0.1:
            raise ValueError(f"foot_lock.ik_tolerance must be in (0, 0.1] m, got {self.ik_tolerance}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
