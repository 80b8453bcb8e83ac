"""The data pipeline's config dataclasses: retargeting, gait labels and contacts, split, tripod augmentation, dataset.

Torch-free, so that the profile schema (:mod:`quadgen.stages.config`) loads without torch; the modules
that run each step (:mod:`quadgen.data.retarget`, :mod:`quadgen.data.gait`, :mod:`quadgen.data.split`,
:mod:`quadgen.data.augment`, :mod:`quadgen.data.dataset`) re-export their config. Also here: the split
names and the measured dog dimensions that the retargeting defaults to.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import asdict, dataclass, field
from typing import Annotated, Any

from pydantic import Field

from quadgen.utils.mapping import dataclass_from_mapping
from quadgen.utils.schema import NonNegativeInt, OpenFraction, PositiveInt
from quadgen.vocabulary import FOOT_NAMES, GAITS

TRAIN, VAL, TEST = "train", "val", "test"
SPLITS = (TRAIN, VAL, TEST)
#: the splits a training run never sees
HELD_OUT = (VAL, TEST)

DOG_BODY_LENGTH = 0.435  # m, median hip-centre -> shoulder-centre distance while upright (walk/trot/run takes)
DOG_LEG_LENGTH = 0.448   # m, hind leg bone chain hip -> knee -> hock -> toe (0.160 + 0.180 + 0.108)
DOG_HIP_HEIGHT = 0.378   # m, median height of the hip keypoints (16, 20) while walking


@dataclass(frozen=True)
class RetargetConfig:
    """Every choice of :func:`quadgen.data.retarget.retarget_take` (see that module's docstring)."""

    # scale: 'body_length' | 'leg_length' | a number
    scale: float | str = "body_length"
    dog_body_length: float = DOG_BODY_LENGTH
    dog_leg_length: float = DOG_LEG_LENGTH
    # heading: 'travel' | 'initial' | 'none' | a fixed turn about z in rad
    heading: float | str = "travel"
    root_position: str = "limbs"   # 'limbs' | 'spine'
    forward: str = "limbs"         # 'limbs' | 'spine'
    root_height_offset: float = 0.0  # m added to the root only (toes stay), after the ground shift
    toe_lateral_offset: float = 0.0  # m, outward (+) shift of every toe target in the trunk frame
    # toe_height: 'dog' = the scaled dog toe's own height (contacts stay on the
    # ground whatever the root choice); 'leg' = leg root height + the dog's leg vector
    toe_height: str = "dog"
    # ground
    ground_quantile: float = 0.25
    clamp_ground: bool = True
    # contacts and pinning
    pin_contacts: bool = True
    pin_height: bool = True
    contact_height: float = 0.03   # m above the ground
    contact_speed: float = 0.5     # m/s horizontal toe speed
    min_contact_frames: int = 3
    blend_frames: int = 4
    # smoothing
    filter: str = "butterworth"    # 'butterworth' | 'savgol' | 'none'
    filter_order: int = 2
    root_cutoff_hz: float = 8.0
    toe_cutoff_hz: float = 10.0
    joint_cutoff_hz: float | None = 12.0  # None: no joint smoothing
    # keep the unsmoothed IK angles of a leg while its foot is in contact (blended
    # over ``blend_frames``), so joint smoothing cannot make pinned feet slide
    smooth_keeps_contacts: bool = True
    savgol_window: int = 9
    savgol_polyorder: int = 3
    ik_refine_iters: int = 6
    # raise the root where a leg cannot fold enough to keep its toe above the
    # ground (a lying or sitting dog), then solve the IK again
    lift_root_to_clear_ground: bool = True
    # a frame is "upright" where the dog's hip keypoints are above this
    # fraction of their walking height (lying and sitting frames are not)
    upright_hip_fraction: float = 0.5

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def public_a1_like(cls, **changes: Any) -> "RetargetConfig":
        """The geometry of the public A1 retargeting, measured on its clips.

        Fitting the public A1 clips to the takes shows root = 0.825 x
        Rz(0.47 pi) x (pelvis + neck) / 2 with the height 0.04 m lower, the
        trunk pitch of the neck - pelvis line, and toes about 2.5 cm inside
        the thigh joints. Here: scale 0.825, spine root and forward axis, the
        same heading turn, root 0.055 m below this module's ground-shifted
        height (= 0.04 m below the scaled spine midpoint, the ground shift
        being ~+0.018 m), toe targets 0.025 m inwards. IK, ground, pinning
        and filters stay this module's.
        """
        base: dict[str, Any] = dict(
            scale=0.825, root_position="spine", forward="spine", heading=0.47 * math.pi,
            root_height_offset=-0.055, toe_lateral_offset=-0.025,
        )
        base.update(changes)
        return cls(**base)


DATASET_GAITS = GAITS


@dataclass(frozen=True)
class ContactConfig:
    """How contacts are read off a clip (see :func:`quadgen.data.gait.clip_contacts`).

    A foot is in contact when the lowest point of its toe sphere is less than
    ``height_threshold`` above the ground, its horizontal speed is below
    ``speed_threshold`` (None: no speed test) and it is not *tucked*.

    ``ground`` says where the ground is: ``'zero'`` the plane z = 0;
    ``'clip'`` one height per clip, the ``ground_quantile`` quantile of the
    per-frame lowest toe (robust to mocap whose toes hover or sink a few
    centimetres, and to flight phases); ``'foot'`` one height per foot, the
    ``ground_quantile`` quantile of that foot's own height (for data whose
    trunk height or tilt is wrong, so that each foot sits at its own level).

    ``tuck_margin``: a foot is tucked (held up, never in contact) at a frame
    where its trunk-frame toe height, averaged over ``tuck_window_s``, is more
    than ``tuck_margin`` above the mean of the other three feet's averages. A
    stepping leg rises and falls around the others' level, a leg held up stays
    above it; None disables the test.
    """

    height_threshold: float = 0.03
    speed_threshold: float | None = 0.6
    ground: str = "clip"
    ground_quantile: float = 0.1
    tuck_margin: float | None = None
    tuck_window_s: float = 1.0

    def __post_init__(self) -> None:
        if self.ground not in ("zero", "clip", "foot"):
            raise ValueError(f"ContactConfig.ground must be 'zero', 'clip' or 'foot', got {self.ground!r}")


@dataclass(frozen=True)
class GaitConfig:
    """Window and threshold settings of the labelling rule (:mod:`quadgen.data.gait`'s docstring)."""

    window_s: float = 1.0
    hop_s: float = 0.25
    min_window_s: float = 0.3
    smooth_s: float = 0.05
    stand_duty: float = 0.85
    stand_speed: float = 0.15
    tripod_off_duty: float = 0.15
    tripod_support_duty: float = 0.2
    pair_agreement: float = 0.7
    pair_margin: float = 0.15
    walk_support3: float = 0.6
    flight_min: float = 0.05
    gallop_max_duty: float = 0.5
    step_min_duty: float = 0.05
    step_max_duty: float = 0.95
    locomotion_speed: float = 0.2
    contact: ContactConfig | None = None  # None: ROBOT_CONTACT of the clip's robot

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> "GaitConfig":
        d = dict(d or {})
        contact = d.pop("contact", None)
        if isinstance(contact, dict):
            contact = dataclass_from_mapping(ContactConfig, contact, "gait.contact")
        return dataclass_from_mapping(cls, {**d, "contact": contact}, "gait")


@dataclass(frozen=True)
class SplitConfig:
    test_fraction: OpenFraction = 0.15
    window_frames: PositiveInt = 61
    guard_frames: int | None = None  # default: window_frames
    min_part_frames: int | None = None  # default: window_frames
    salt: str = "quadgen-split-v1"
    #: fraction carved from the training side as a validation split (0: none)
    validation_fraction: float = 0.0
    #: per-gait validation (rule 5 of :mod:`quadgen.data.split`, 0: off): every gait gets validation
    #: parts of at least this many frames (the longest evaluated window: context + longest transition)
    validation_window_frames: NonNegativeInt = 0
    #: rule 5: validation frames per gait, as a fraction of its training frames (at least one window)
    validation_gait_fraction: float = 0.15
    #: rule 5: training frames dropped between a training part and the validation part cut from it
    validation_guard_frames: NonNegativeInt = 10
    #: rule 5: a training part keeps at least this many frames when validation is cut from it
    validation_min_train_frames: PositiveInt = 30

    def __post_init__(self) -> None:
        if not 0.0 < self.test_fraction < 1.0:
            raise ValueError(f"split.test_fraction must be in (0, 1), got {self.test_fraction}")
        if not 0.0 <= self.validation_fraction < 1.0 - self.test_fraction:
            raise ValueError(f"split.validation_fraction must be in [0, 1 - test_fraction = "
                             f"{1.0 - self.test_fraction:g}), got {self.validation_fraction}")
        if self.window_frames < 1:
            raise ValueError(f"split.window_frames must be >= 1, got {self.window_frames}")
        if not 0.0 <= self.validation_gait_fraction < 1.0:
            raise ValueError(f"split.validation_gait_fraction must be in [0, 1), got {self.validation_gait_fraction}")
        for name in ("validation_window_frames", "validation_guard_frames"):
            if getattr(self, name) < 0:
                raise ValueError(f"split.{name} must be >= 0, got {getattr(self, name)}")
        if self.validation_min_train_frames < 1:
            raise ValueError(f"split.validation_min_train_frames must be >= 1, got {self.validation_min_train_frames}")
        for name in ("guard_frames", "min_part_frames"):
            v = getattr(self, name)
            if v is not None and v < 0:
                raise ValueError(f"split.{name} must be >= 0 or null, got {v}")

    @property
    def guard(self) -> int:
        return self.window_frames if self.guard_frames is None else self.guard_frames

    @property
    def min_part(self) -> int:
        return self.window_frames if self.min_part_frames is None else self.min_part_frames

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> "SplitConfig":
        return dataclass_from_mapping(cls, d, "split")


@dataclass(frozen=True)
class TripodAugmentConfig:
    """The synthetic tripods' wave gait (:mod:`quadgen.data.tripod_synthesis`, whose docstring gives the method)."""

    enabled: bool = True
    lifted_foot: str = "FL"  # the paper's tripod keeps the left forefoot up
    #: forward speeds (m/s) of the clips put in the training split, one clip each
    train_speeds: tuple[Annotated[float, Field(ge=0.05, le=1.5)], ...] = (0.25, 0.35, 0.45, 0.55)
    #: forward speeds (m/s) of the clips put in the test split
    test_speeds: tuple[Annotated[float, Field(ge=0.05, le=1.5)], ...] = (0.3, 0.5)
    #: yaw rates (rad/s), cycled over the clips in plan order (train, then test)
    yaw_rates: tuple[Annotated[float, Field(ge=-1.0, le=1.0)], ...] = (0.0, 0.15, -0.15)
    duration_s: Annotated[float, Field(ge=0.5, le=60.0)] = 3.0  # s per clip
    #: share of the cycle each support leg is down; >= 2/3 so that two legs never swing together
    duty_factor: Annotated[float, Field(ge=0.67, lt=1.0)] = 0.8
    stride_length_m: Annotated[float, Field(gt=0.05, le=0.6)] = 0.3  # m the trunk travels per cycle
    max_stride_hz: Annotated[float, Field(gt=0.1, le=5.0)] = 1.6  # cycles per second, at most (faster: all-down gaps under 2 frames at 30 fps)
    step_height_m: Annotated[float, Field(ge=0.02, le=0.2)] = 0.07  # swing toe apex above the ground
    lift_height_m: Annotated[float, Field(ge=0.05, le=0.3)] = 0.12  # held toe above the ground
    tuck_back_m: Annotated[float, Field(ge=0.0, le=0.2)] = 0.04  # held toe behind its standing place
    #: the front support foot moved this far toward the midline (the support triangle holds the trunk)
    front_foot_inset_m: Annotated[float, Field(ge=0.0, le=0.12)] = 0.06
    #: per swing, the sway target from the remaining feet's segment toward the triangle's centroid
    support_margin_fraction: Annotated[float, Field(ge=0.0, le=1.0)] = 0.3
    max_shift_m: Annotated[float, Field(ge=0.0, le=0.2)] = 0.08  # m, the trunk's sway at most
    height_offset_m: Annotated[float, Field(ge=-0.15, le=0.05)] = -0.02  # m, trunk height from standing
    max_residual_m: Annotated[float, Field(gt=0.0, le=0.05)] = 0.005  # m, leg-IK toe error allowed

    def __post_init__(self) -> None:
        if self.lifted_foot not in FOOT_NAMES:
            raise ValueError(f"augment.lifted_foot must be one of {FOOT_NAMES}, got {self.lifted_foot!r}")
        if not self.yaw_rates:
            raise ValueError("augment.yaw_rates: give at least one yaw rate (0.0 for straight clips)")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for key in ("train_speeds", "test_speeds", "yaw_rates"):
            d[key] = list(d[key])
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> "TripodAugmentConfig":
        d = dict(d or {})
        for key in ("train_speeds", "test_speeds", "yaw_rates"):
            if key in d:
                d[key] = tuple(d[key])
        return dataclass_from_mapping(cls, d, "augment")


@dataclass(frozen=True)
class ContactFixConfig:
    """Ground-contact repair of the clips of some source folders (:mod:`quadgen.data.contact_fix`)."""

    enabled: bool = True
    #: source folders (``quadgen.data.gait.source_group``) whose clips are repaired
    sources: tuple[str, ...] = ("arclab_aliengo",)
    #: only clips whose dominant raw gait label is one of these (the tripod: the clip the AMP data needs;
    #: the others keep the segments, and so the split, they had)
    labels: tuple[str, ...] = ("tripod",)
    #: running majority over this many seconds on the contacts before runs are locked
    smooth_s: Annotated[float, Field(ge=0.0, le=0.5)] = 0.05
    #: a foot never in contact (a held-up paw) is raised until its lowest point is this high (m)
    held_clearance_m: Annotated[float, Field(ge=0.0, le=0.2)] = 0.08
    max_residual_m: Annotated[float, Field(gt=0.0, le=0.05)] = 0.01  # m, leg-IK toe error allowed

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["sources"] = list(self.sources)
        d["labels"] = list(self.labels)
        return d


@dataclass(frozen=True)
class DatasetConfig:
    fps: float = 30.0
    gaits: tuple[str, ...] = DATASET_GAITS
    min_segment_s: float = 0.5
    gait: GaitConfig = field(default_factory=GaitConfig)
    split: SplitConfig = field(default_factory=SplitConfig)
    augment: TripodAugmentConfig = field(default_factory=TripodAugmentConfig)
    augment_splits: tuple[str, ...] = (TRAIN, TEST)
    #: the foot the dataset's tripod holds up (the paper's: FL); a real tripod clip lifting
    #: another front foot is replaced by its left-right mirror (:mod:`quadgen.data.mirror`).
    #: None keeps every clip as recorded.
    tripod_lifted_foot: str | None = "FL"
    #: ground-contact repair of the clips of some source folders, before labelling (:mod:`quadgen.data.contact_fix`)
    contact_fix: ContactFixConfig = field(default_factory=ContactFixConfig)
    #: raw labels whose runs take part in the split plan (guards, hashes) without becoming segments: the
    #: trot/walk runs that were the synthetic tripods' sources until issue 21, so the real split stays as it was
    split_context_labels: tuple[str, ...] = ("trot", "walk")
    #: gaits whose real test clips also join the AMP expert data (AMP is scored on command tracking,
    #: not on clips; the generator's split is untouched): the tripod's one real clip is in its test split
    expert_real_test_gaits: tuple[str, ...] = ("tripod",)

    def __post_init__(self) -> None:
        if self.tripod_lifted_foot is not None and self.tripod_lifted_foot not in FOOT_NAMES:
            raise ValueError(f"dataset.tripod_lifted_foot must be one of {FOOT_NAMES} or null, "
                             f"got {self.tripod_lifted_foot!r}")
        if self.tripod_lifted_foot is not None and self.augment.enabled \
                and self.augment.lifted_foot != self.tripod_lifted_foot:
            raise ValueError(f"dataset.tripod_lifted_foot {self.tripod_lifted_foot!r} and augment.lifted_foot "
                             f"{self.augment.lifted_foot!r} differ: real and synthetic tripods would lift other feet")
        unknown = sorted(set(self.expert_real_test_gaits) - set(GAITS))
        if unknown:
            raise ValueError(f"dataset.expert_real_test_gaits: unknown gait(s) {unknown}; the gaits are {list(GAITS)}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "fps": self.fps,
            "gaits": list(self.gaits),
            "min_segment_s": self.min_segment_s,
            "gait": self.gait.to_dict(),
            "split": self.split.to_dict(),
            "augment": self.augment.to_dict(),
            "augment_splits": list(self.augment_splits),
            "tripod_lifted_foot": self.tripod_lifted_foot,
            "contact_fix": self.contact_fix.to_dict(),
            "split_context_labels": list(self.split_context_labels),
            "expert_real_test_gaits": list(self.expert_real_test_gaits),
        }

    @classmethod
    def from_sections(
        cls,
        fps: float = 30.0,
        gait: dict[str, Any] | None = None,
        split: dict[str, Any] | None = None,
        augment: dict[str, Any] | None = None,
        dataset: dict[str, Any] | None = None,
    ) -> "DatasetConfig":
        """From the ``data`` section of a profile: ``fps`` and the ``gait``, ``split``,
        ``augment`` and ``dataset`` dicts (``dataset`` may set ``gaits``,
        ``min_segment_s``, ``augment_splits``)."""
        extra = dict(dataset or {})
        known = {"gaits", "min_segment_s", "augment_splits", "tripod_lifted_foot", "contact_fix",
                 "split_context_labels", "expert_real_test_gaits"}
        unknown = sorted(set(extra) - known)
        if unknown:
            raise ValueError(f"dataset: unknown key(s) {unknown}; known keys: {sorted(known)}")
        return cls.from_dict({"fps": fps, "gait": gait, "split": split, "augment": augment, **extra})

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> "DatasetConfig":
        d = dict(d or {})
        return cls(
            fps=float(d.get("fps", 30.0)),
            gaits=tuple(d.get("gaits", DATASET_GAITS)),
            min_segment_s=float(d.get("min_segment_s", 0.5)),
            gait=GaitConfig.from_dict(d.get("gait")),
            split=SplitConfig.from_dict(d.get("split")),
            augment=TripodAugmentConfig.from_dict(d.get("augment")),
            augment_splits=tuple(d.get("augment_splits", (TRAIN, TEST))),
            tripod_lifted_foot=d.get("tripod_lifted_foot", "FL"),
            contact_fix=dataclass_from_mapping(ContactFixConfig, d.get("contact_fix") or {}, "dataset.contact_fix"),
            split_context_labels=tuple(d.get("split_context_labels", ("trot", "walk"))),
            expert_real_test_gaits=tuple(d.get("expert_real_test_gaits", ("tripod",))),
        )
