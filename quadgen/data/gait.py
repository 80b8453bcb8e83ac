"""Automatic gait labels from the footfall pattern.

Everything here works on a contact array ``contacts`` of shape (T, 4), bool, in
the canonical foot order **FR, FL, RR, RL**, sampled at ``fps``. Contacts of a
:class:`~quadgen.data.clip.MotionClip` come from :func:`clip_contacts`: toe
sphere height above a robust per-clip ground estimate below
``height_threshold`` and horizontal toe speed below ``speed_threshold``, with
thresholds per robot (:data:`ROBOT_CONTACT`, from the robot's module in
:mod:`quadgen.robots.zoo`: A1 2.5 cm / 0.6 m/s, AlienGo and Laikago
3.5 cm / 0.8 m/s) and per source folder (:data:`SOURCE_CONTACT`: the
video-extracted ``arclab_aliengo`` clips have sliding stance feet and a trunk
too low and tilted, so there each foot is measured against its own lowest
level, without a speed test, and a leg whose trunk-frame toe height stays
5 cm above the other legs' is taken as held up; see :class:`ContactConfig`).

The rule
========
The clip is cut into windows of ``window_s`` seconds (default 1 s) every
``hop_s`` seconds (default 0.25 s); one extra window is aligned with the end of
the clip so that every frame is covered. A clip shorter than one window but at
least ``min_window_s`` long is one window; shorter clips get no window (their
frames are ``unknown``). The contact signal is first cleaned by a running
majority filter of ``smooth_s`` seconds (odd number of frames, at least 3 when
``smooth_s * fps >= 1.5``), which removes isolated flipped bits.

Per window (all batched over windows):

* ``duty_<foot>``: fraction of frames the foot is in contact (duty factor);
* ``diagonal``: fraction of frames where the diagonal pairs share contact state,
  mean over (FR, RL) and (FL, RR);
* ``lateral``: same for the same-side pairs (FR, RR) and (FL, RL);
* ``girdle``: same for the front pair (FR, FL) and the rear pair (RR, RL);
  high in a bound or a pronk;
* ``flight``: fraction of frames with no foot on the ground;
* ``support3``: fraction of frames with at least three feet on the ground;
* ``speed``: mean horizontal trunk speed (m/s) when a speed track is given;
* ``period_s``: stride period, the mean interval between successive
  touchdowns (contact onsets) of the same foot;
* ``phase_FL``, ``phase_RR``, ``phase_RL``: touchdown phase of each foot in the
  stride of FR (0..1, circular mean over FR's touchdowns; nan where undefined);
  trot ~ (0.5, 0.5, 0), pace ~ (0.5, 0, 0.5), lateral-sequence walk
  ~ (0.5, 0.75, 0.25);
* ``lateral_sequence``: 1 if RL lands before RR in FR's stride (a lateral
  sequence: hind foot then the fore foot of the same side), 0 if diagonal
  sequence, nan if undefined;
* ``lifted_foot``: index of the foot with the lowest duty factor.

The label is the first rule that holds, in this order:

1. ``stand``: every duty factor >= ``stand_duty`` (0.85) and, when a speed is
   given, speed < ``stand_speed`` (0.15 m/s).
2. ``tripod``: exactly one foot has duty <= ``tripod_off_duty`` (0.15: held up
   nearly all the window), each of the other three has duty in
   [``tripod_support_duty``, ``step_max_duty``] = [0.2, 0.95] (they carry the
   body *and* step) and, when a speed is given, speed >= ``locomotion_speed``
   (0.2 m/s): a dog standing with a paw raised is not a tripod gait.
3. ``trot``: ``diagonal`` >= ``pair_agreement`` (0.7) and ``diagonal`` -
   ``lateral`` >= ``pair_margin`` (0.15). A flying trot is a trot; so is a
   trot on the spot.
4. ``pace``: ``lateral`` >= ``pair_agreement`` and ``lateral`` - ``diagonal`` >=
   ``pair_margin``.
5. ``walk``: ``support3`` >= ``walk_support3`` (0.6, three or four feet down most
   of the time) and ``flight`` < ``flight_min`` (0.05): a four-beat walk (its
   sequence is reported in ``lateral_sequence`` but not required).
6. ``gallop``: every foot steps (duty in [``step_min_duty``, ``step_max_duty``]
   = [0.05, 0.95]), speed >= ``locomotion_speed`` when a speed is given, and
   ``flight`` >= ``flight_min``, or mean duty <= ``gallop_max_duty`` (0.5), or
   ``girdle`` >= ``pair_agreement`` (bound, pronk): the asymmetric, fast gaits
   (transverse or rotary gallop, canter, bound). The stepping and speed
   conditions keep out postures such as sitting up on the hind legs.
7. otherwise ``unknown``.

Per-frame labels are the majority over the windows covering the frame (ties
broken by the order of :data:`LABELS`). The paper's four gaits are
``gallop``, ``tripod``, ``trotting`` (= ``trot``) and ``pacing`` (= ``pace``)
(:func:`dataset_gait`); ``walk``, ``stand`` and ``unknown`` are not kept.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.robots import get_kinematics, get_robot
from quadgen.robots.ik import solve_leg_ik
from quadgen.robots.zoo import ROBOTS, robot_of_folder
from quadgen.utils.mapping import dataclass_from_mapping
from quadgen.vocabulary import FOOT_NAMES, GAIT_LABELS, GAITS, STYLE_OF_LABEL

LABELS = GAIT_LABELS
DATASET_GAITS = GAITS
GAIT_MAP = STYLE_OF_LABEL

FR, FL, RR, RL = range(4)
_DIAGONAL = ((FR, RL), (FL, RR))
_LATERAL = ((FR, RR), (FL, RL))
_GIRDLE = ((FR, FL), (RR, RL))


def dataset_gait(label: str) -> str | None:
    """Map a raw label (trot, pace, gallop, tripod, ...) to the paper's gait name, or None."""
    if label in DATASET_GAITS:
        return label
    return GAIT_MAP.get(label)


# ------------------------------------------------------------------ configs
@dataclass(frozen=True)
class ContactConfig:
    """How contacts are read off a clip (see :func:`clip_contacts`).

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


# The thresholds, with their reasons, are the robots' own (quadgen.robots.zoo, one module per robot).
#: Per robot: the contact thresholds of its clips.
ROBOT_CONTACT: dict[str, ContactConfig] = {name: ContactConfig(**r.contact) for name, r in ROBOTS.items()}
#: Per source folder, overriding the robot's entry (e.g. the video-extracted ``arclab_aliengo`` clips).
SOURCE_CONTACT: dict[str, ContactConfig] = {
    f.folder: ContactConfig(**f.contact) for r in ROBOTS.values() for f in r.clip_folders if f.contact is not None
}

#: the raw dog takes (retargeted by quadgen.data.retarget), then every robot's clip folders.
KNOWN_SOURCES = ("ai4animation_dog_keypoints", *robot_of_folder())


def source_group(clip_or_source: "MotionClip | str") -> str:
    """The top-level source folder of a clip, e.g. ``'amp_a1'`` for ``'amp_a1/trot0.txt'``.

    ``clip.meta['source_group']`` wins when set. Otherwise: a known source
    folder anywhere in a relative (data-folder) path; else the first folder of a
    relative path, ``'external'`` for an absolute one (a file read from outside the
    data folder: no folder's contact rules, whatever its parent folder is called),
    ``'other'`` for a bare file name and ``'unknown'`` for an empty source.
    """
    if isinstance(clip_or_source, str):
        src = clip_or_source
    else:
        if clip_or_source.meta.get("source_group"):
            return str(clip_or_source.meta["source_group"])
        src = clip_or_source.source
    src = str(src or "").replace("\\", "/")
    parts = [p for p in src.split("/") if p]
    if src.startswith("/"):
        return "external"
    for p in parts:
        if p in KNOWN_SOURCES:
            return p
    if not parts:
        return "unknown"
    if len(parts) == 1:
        return "other"
    return parts[0]


def contact_config_for(robot: str, source: str | None = None) -> ContactConfig:
    if source and source in SOURCE_CONTACT:
        return SOURCE_CONTACT[source]
    return ROBOT_CONTACT.get(robot, ContactConfig())


@dataclass(frozen=True)
class GaitConfig:
    """Window and threshold settings of the labelling rule (module docstring)."""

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


class WindowLabel(NamedTuple):
    start: int  # first frame
    end: int  # one past the last frame
    label: str
    scores: dict[str, float]


# ----------------------------------------------------------------- contacts
def clip_contacts(clip: "MotionClip", cfg: ContactConfig | GaitConfig | None = None) -> Tensor:
    """(T, 4) bool contacts of a clip; thresholds per source/robot unless ``cfg`` sets them."""
    if isinstance(cfg, GaitConfig):
        cfg = cfg.contact
    if cfg is None:
        cfg = contact_config_for(clip.robot, source_group(clip))
    height = clip.foot_height
    if cfg.ground == "clip":
        height = height - torch.quantile(height.min(dim=1).values, cfg.ground_quantile)
    elif cfg.ground == "foot":
        height = height - torch.quantile(height, cfg.ground_quantile, dim=0, keepdim=True)
    contact = height < cfg.height_threshold
    if cfg.speed_threshold is not None:
        contact = contact & (clip.foot_vel_world[..., :2].norm(dim=-1) < cfg.speed_threshold)
    if cfg.tuck_margin is not None:
        contact = contact & ~tucked_feet(clip.foot_pos_base[..., 2], clip.fps, cfg.tuck_margin, cfg.tuck_window_s)
    return contact


def tucked_feet(toe_z_base: Tensor, fps: float, margin: float, window_s: float = 1.0) -> Tensor:
    """(T, 4) bool: the foot's running-mean trunk-frame height exceeds the others' mean by ``margin``."""
    T = toe_z_base.shape[0]
    k = max(1, min(int(round(window_s * fps)), T))
    k = k if k % 2 == 1 else k - 1
    x = toe_z_base.to(torch.float64).T.unsqueeze(0)  # (1, 4, T)
    avg = torch.nn.functional.avg_pool1d(x, k, stride=1, padding=k // 2, count_include_pad=False)[0].T  # (T, 4)
    others = (avg.sum(dim=1, keepdim=True) - avg) / 3.0
    return (avg - others) > margin


def clip_speed(clip: "MotionClip") -> Tensor:
    """(T,) horizontal trunk speed in m/s."""
    return clip.root_lin_vel_world[:, :2].norm(dim=-1)


def smooth_contacts(contacts: Tensor, frames: int) -> Tensor:
    """Running majority over ``frames`` (odd) frames; the ends use the frames available."""
    contacts = torch.as_tensor(contacts, dtype=torch.bool)
    if frames <= 1 or contacts.shape[0] < frames:
        return contacts
    x = contacts.to(torch.float64).T.unsqueeze(0)  # (1, 4, T)
    avg = torch.nn.functional.avg_pool1d(x, frames, stride=1, padding=frames // 2, count_include_pad=False)
    return (avg[0].T > 0.5)


def _smooth_frames(cfg: GaitConfig, fps: float) -> int:
    n = int(round(cfg.smooth_s * fps))
    if n <= 1:
        return 1
    return n if n % 2 == 1 else n + 1


def window_starts(num_frames: int, length: int, hop: int) -> list[int]:
    """Window starts every ``hop`` frames plus one aligned with the end."""
    if num_frames < length:
        return []
    starts = list(range(0, num_frames - length + 1, hop))
    if starts[-1] != num_frames - length:
        starts.append(num_frames - length)
    return starts


# -------------------------------------------------------------- the features
def window_features(windows: Tensor, fps: float, speed: Tensor | None = None) -> dict[str, Tensor]:
    """Features of contact windows (W, L, 4) bool -> dict of (W,) tensors (or (W, 4))."""
    x = windows.to(torch.float64)
    W, L, _ = x.shape
    feats: dict[str, Tensor] = {}
    duty = x.mean(dim=1)  # (W, 4)
    feats["duty"] = duty

    def agreement(pairs):
        return torch.stack([(windows[..., a] == windows[..., b]).to(torch.float64).mean(1) for a, b in pairs]).mean(0)

    feats["diagonal"] = agreement(_DIAGONAL)
    feats["lateral"] = agreement(_LATERAL)
    feats["girdle"] = agreement(_GIRDLE)
    n_down = x.sum(dim=2)  # (W, L)
    feats["flight"] = (n_down == 0).to(torch.float64).mean(1)
    feats["support3"] = (n_down >= 3).to(torch.float64).mean(1)
    feats["mean_support"] = n_down.mean(1)
    if speed is not None:
        feats["speed"] = speed.to(torch.float64).mean(1)

    # touchdowns: contact now, not in the previous frame (frame 0 never counts)
    onset = torch.zeros_like(windows)
    onset[:, 1:] = windows[:, 1:] & ~windows[:, :-1]
    idx = torch.arange(L).view(1, L, 1).expand(W, L, 4)
    last_on = torch.cummax(torch.where(onset, idx, torch.full_like(idx, -1)), dim=1).values  # (W, L, 4)
    prev_on = torch.cat([torch.full_like(last_on[:, :1], -1), last_on[:, :-1]], dim=1)
    valid = onset & (prev_on >= 0)
    intervals = torch.where(valid, (idx - prev_on).to(torch.float64), torch.zeros((), dtype=torch.float64))
    count = valid.sum(dim=(1, 2))
    period = intervals.sum(dim=(1, 2)) / count.clamp_min(1)
    period = torch.where(count > 0, period, torch.full_like(period, math.nan))  # frames
    feats["period_s"] = period / fps

    # phase of each foot's touchdown in FR's stride, circular mean over FR touchdowns
    ref = onset[..., FR] & (last_on >= 0).all(dim=2)  # (W, L)
    delta = (idx - last_on).to(torch.float64)  # frames since each foot last landed
    angle = 2 * math.pi * delta / period.view(W, 1, 1)
    c = torch.where(ref.unsqueeze(-1), torch.cos(angle), torch.zeros((), dtype=torch.float64)).sum(1)
    s = torch.where(ref.unsqueeze(-1), torch.sin(angle), torch.zeros((), dtype=torch.float64)).sum(1)
    phase = torch.remainder(-torch.atan2(s, c) / (2 * math.pi), 1.0)  # (W, 4)
    has_ref = (ref.sum(1) > 0) & torch.isfinite(period)
    phase = torch.where(has_ref.unsqueeze(-1), phase, torch.full_like(phase, math.nan))
    for foot in (FL, RR, RL):
        feats[f"phase_{FOOT_NAMES[foot]}"] = phase[:, foot]
    seq = (phase[:, RL] < phase[:, RR]).to(torch.float64)
    feats["lateral_sequence"] = torch.where(has_ref, seq, torch.full_like(seq, math.nan))
    feats["lifted_foot"] = duty.argmin(dim=1).to(torch.float64)
    return feats


def classify_features(feats: dict[str, Tensor], cfg: GaitConfig) -> Tensor:
    """(W,) label indices into :data:`LABELS` by the ordered rule of the module docstring."""
    duty = feats["duty"]
    W = duty.shape[0]
    label = torch.full((W,), LABELS.index("unknown"), dtype=torch.long)
    decided = torch.zeros(W, dtype=torch.bool)

    def assign(name: str, cond: Tensor) -> None:
        nonlocal label, decided
        take = cond & ~decided
        label = torch.where(take, torch.full_like(label, LABELS.index(name)), label)
        decided = decided | take

    stand = (duty >= cfg.stand_duty).all(dim=1)
    if "speed" in feats:
        stand = stand & (feats["speed"] < cfg.stand_speed)
    assign("stand", stand)

    moving = torch.ones(W, dtype=torch.bool)
    if "speed" in feats:
        moving = feats["speed"] >= cfg.locomotion_speed
    off = duty <= cfg.tripod_off_duty
    low = duty.argmin(dim=1, keepdim=True)
    others_min = duty.scatter(1, low, torch.full_like(duty[:, :1], math.inf)).min(dim=1).values
    others_max = duty.scatter(1, low, torch.full_like(duty[:, :1], -math.inf)).max(dim=1).values
    tripod = (off.sum(1) == 1) & (others_min >= cfg.tripod_support_duty) & (others_max <= cfg.step_max_duty)
    assign("tripod", tripod & moving)

    diag, lat = feats["diagonal"], feats["lateral"]
    assign("trot", (diag >= cfg.pair_agreement) & (diag - lat >= cfg.pair_margin))
    assign("pace", (lat >= cfg.pair_agreement) & (lat - diag >= cfg.pair_margin))
    assign("walk", (feats["support3"] >= cfg.walk_support3) & (feats["flight"] < cfg.flight_min))
    steps = ((duty >= cfg.step_min_duty) & (duty <= cfg.step_max_duty)).all(dim=1)
    asymmetric = (
        (feats["flight"] >= cfg.flight_min)
        | (duty.mean(1) <= cfg.gallop_max_duty)
        | (feats["girdle"] >= cfg.pair_agreement)
    )
    assign("gallop", asymmetric & steps & moving)
    return label


def _scores(feats: dict[str, Tensor], w: int) -> dict[str, float]:
    out: dict[str, float] = {}
    for k, v in feats.items():
        if k == "duty":
            for f, name in enumerate(FOOT_NAMES):
                out[f"duty_{name}"] = float(v[w, f])
        else:
            out[k] = float(v[w])
    return out


# ---------------------------------------------------------------- labelling
def _as_speed(speed: Tensor | float | None, T: int) -> Tensor | None:
    if speed is None:
        return None
    speed = torch.as_tensor(speed, dtype=torch.float64)
    if speed.dim() == 0:
        speed = speed.expand(T)
    if speed.shape != (T,):
        raise ValueError(f"speed must be a scalar or have shape ({T},), got {tuple(speed.shape)}")
    return speed


def _windows(T: int, fps: float, cfg: GaitConfig) -> tuple[list[int], int]:
    length = max(1, int(round(cfg.window_s * fps)))
    hop = max(1, int(round(cfg.hop_s * fps)))
    if T < length:
        if T >= max(2, int(round(cfg.min_window_s * fps))):
            return [0], T
        return [], length
    return window_starts(T, length, hop), length


def _label_windows_tensors(contacts: Tensor, fps: float, speed: Tensor | float | None, cfg: GaitConfig):
    contacts = torch.as_tensor(contacts, dtype=torch.bool)
    if contacts.dim() != 2 or contacts.shape[1] != 4:
        raise ValueError(f"contacts must have shape (T, 4), got {tuple(contacts.shape)}")
    T = contacts.shape[0]
    speed = _as_speed(speed, T)
    starts, length = _windows(T, fps, cfg)
    if not starts:
        return [], length, None, None
    contacts = smooth_contacts(contacts, _smooth_frames(cfg, fps))
    index = torch.tensor(starts).unsqueeze(1) + torch.arange(length).unsqueeze(0)  # (W, L)
    feats = window_features(contacts[index], fps, None if speed is None else speed[index])
    labels = classify_features(feats, cfg)
    return starts, length, labels, feats


def label_windows(
    contacts: Tensor, fps: float, speed: Tensor | float | None = None, cfg: GaitConfig | None = None
) -> list[WindowLabel]:
    """Label every window of a (T, 4) contact array; returns (start, end, label, scores) tuples."""
    cfg = cfg or GaitConfig()
    starts, length, labels, feats = _label_windows_tensors(contacts, fps, speed, cfg)
    return [
        WindowLabel(s, s + length, LABELS[int(labels[w])], _scores(feats, w)) for w, s in enumerate(starts)
    ]


def label_frames(
    contacts: Tensor, fps: float, speed: Tensor | float | None = None, cfg: GaitConfig | None = None
) -> list[str]:
    """Per-frame labels: the majority label of the windows that cover each frame."""
    cfg = cfg or GaitConfig()
    T = int(torch.as_tensor(contacts).shape[0])
    starts, length, labels, _ = _label_windows_tensors(contacts, fps, speed, cfg)
    if not starts:
        return ["unknown"] * T
    n = len(LABELS)
    delta = torch.zeros(T + 1, n, dtype=torch.long)
    s = torch.tensor(starts)
    ones = torch.ones(len(starts), dtype=torch.long)
    delta.index_put_((s, labels), ones, accumulate=True)
    delta.index_put_((s + length, labels), -ones, accumulate=True)
    votes = delta.cumsum(0)[:T]  # (T, n)
    # ties go to the earlier label in LABELS: subtract a tiny rank-dependent amount
    rank = torch.arange(n, dtype=torch.float64) * 1e-3
    best = (votes.to(torch.float64) - rank).argmax(1)
    best = torch.where(votes.sum(1) > 0, best, torch.full_like(best, LABELS.index("unknown")))
    return [LABELS[i] for i in best.tolist()]


def label_clip(clip: "MotionClip", cfg: GaitConfig | None = None, contacts: Tensor | None = None) -> list[str]:
    """Per-frame raw labels of a clip (contacts from :func:`clip_contacts` unless given)."""
    cfg = cfg or GaitConfig()
    if contacts is None:
        contacts = clip_contacts(clip, cfg)
    return label_frames(contacts, clip.fps, clip_speed(clip), cfg)


def dominant_label(labels: list[str]) -> str:
    """Most frequent label, ``unknown`` only if nothing else occurs; ties by :data:`LABELS` order."""
    counts = Counter(l for l in labels if l != "unknown")
    if not counts:
        return "unknown"
    top = max(counts.values())
    return next(l for l in LABELS if counts.get(l, 0) == top)


def clip_gait(clip: "MotionClip", cfg: GaitConfig | None = None) -> str:
    """The dominant raw label of a clip (trot, pace, gallop, tripod, walk, stand or unknown)."""
    return dominant_label(label_clip(clip, cfg))


def segments_from_labels(labels: list[str] | Tensor) -> list[tuple[int, int, str]]:
    """Runs of equal labels as (start, end, label); ``labels`` as strings or indices into LABELS."""
    if isinstance(labels, Tensor):
        ids = labels.to(torch.long)
    else:
        lookup = {name: i for i, name in enumerate(LABELS)}
        ids = torch.tensor([lookup[l] for l in labels], dtype=torch.long)
    if ids.numel() == 0:
        return []
    change = torch.nonzero(ids[1:] != ids[:-1]).view(-1) + 1
    starts = torch.cat([torch.zeros(1, dtype=torch.long), change])
    ends = torch.cat([change, torch.tensor([ids.numel()])])
    return [(s, e, LABELS[int(ids[s])]) for s, e in zip(starts.tolist(), ends.tolist())]


# --------------------------------------------------------- ideal patterns
# (touchdown phase of FR, FL, RR, RL in the stride, duty factor)
IDEAL_PATTERNS: dict[str, tuple[tuple[float, float, float, float], float]] = {
    "trot": ((0.0, 0.5, 0.5, 0.0), 0.55),
    "pace": ((0.0, 0.5, 0.0, 0.5), 0.55),
    "gallop": ((0.55, 0.45, 0.1, 0.0), 0.3),  # transverse gallop, two flight phases
    "bound": ((0.5, 0.5, 0.0, 0.0), 0.3),
    "walk": ((0.75, 0.25, 0.5, 0.0), 0.75),  # lateral sequence RL, FL, RR, FR
    "tripod": ((0.0, 0.0, 0.5, 0.0), 0.65),  # FL held up, the others step
    "stand": ((0.0, 0.0, 0.0, 0.0), 1.0),
}


def ideal_contacts(
    gait: str,
    num_frames: int,
    fps: float,
    stride_hz: float = 2.0,
    flip_prob: float = 0.0,
    generator: torch.Generator | None = None,
) -> Tensor:
    """(T, 4) bool contacts of an ideal gait pattern, with a fraction ``flip_prob`` of bits flipped."""
    offsets, duty = IDEAL_PATTERNS[gait]
    t = torch.arange(num_frames, dtype=torch.float64).unsqueeze(1) / fps
    phase = torch.remainder(t * stride_hz - torch.tensor(offsets, dtype=torch.float64), 1.0)
    c = phase < duty
    if gait == "tripod":
        c[:, FL] = False
    if flip_prob > 0:
        flip = torch.rand(c.shape, generator=generator, dtype=torch.float64) < flip_prob
        c = c ^ flip
    return c


def ideal_clip(
    robot: str,
    gait: str,
    num_frames: int,
    fps: float = 30.0,
    speed: float = 0.8,
    stride_hz: float = 2.0,
    step_height: float = 0.08,
    lift_height: float = 0.12,
    name: str | None = None,
    source: str = "synthetic/ideal",
) -> "MotionClip":
    """A kinematic clip of ``robot`` walking straight along +x with an ideal footfall pattern.

    Stance toes stay fixed on the ground (toe spheres resting on z = 0), swing
    toes follow a cycloid of ``step_height``; the trunk moves at ``speed`` at
    the standing height, level. For ``tripod`` the FL toe is held
    ``lift_height`` up under its shoulder. Joint angles come from the leg IK.
    Used by tests and examples; the frames are not marked synthetic.
    """
    spec = get_robot(robot)
    kin = get_kinematics(robot)
    offsets, duty = IDEAL_PATTERNS[gait]
    if gait == "stand":
        speed = 0.0
    nominal = kin.foot_positions_base(spec.default_joint_pos.to(torch.float64))  # (4, 3)
    t = torch.arange(num_frames, dtype=torch.float64).unsqueeze(1) / fps  # (T, 1)
    off = torch.tensor(offsets, dtype=torch.float64)
    cyc = t * stride_hz - off  # (T, 4) cycles since the first touchdown
    k = torch.floor(cyc)
    phase = cyc - k

    def stance_x(kk: Tensor) -> Tensor:  # world x of the stance of cycle kk
        t_mid = (kk + off + duty / 2.0) / stride_hz
        return speed * t_mid + nominal[:, 0]

    s = ((phase - duty) / (1.0 - duty)).clamp(0.0, 1.0) if duty < 1 else torch.zeros_like(phase)
    in_swing = phase >= duty
    x0, x1 = stance_x(k), stance_x(k + 1)
    ease = s - torch.sin(2 * math.pi * s) / (2 * math.pi)
    x = torch.where(in_swing, x0 + (x1 - x0) * ease, x0)
    z = torch.where(in_swing, step_height * torch.sin(math.pi * s), torch.zeros_like(s)) + spec.foot_radius
    y = nominal[:, 1].expand(num_frames, 4)
    root_x = speed * t[:, 0]
    if gait == "tripod":
        x[:, FL] = root_x + nominal[FL, 0] - 0.04
        z[:, FL] = spec.foot_radius + lift_height
    toes_w = torch.stack([x, y, z], dim=-1)  # (T, 4, 3)
    root_pos = torch.stack(
        [root_x, torch.zeros(num_frames, dtype=torch.float64),
         torch.full((num_frames,), spec.ground_standing_height, dtype=torch.float64)], dim=-1)
    toes_b = toes_w - root_pos.unsqueeze(1)  # level trunk, heading 0
    joint_pos, _ = solve_leg_ik(robot, toes_b, initial=spec.default_joint_pos.to(torch.float64).expand(num_frames, 12))
    quat = torch.zeros(num_frames, 4, dtype=torch.float64)
    quat[:, 0] = 1.0
    return MotionClip(
        name=name or f"ideal_{gait}",
        robot=robot,
        fps=fps,
        root_pos=root_pos,
        root_quat=quat,
        joint_pos=joint_pos,
        source=source,
        licence="synthetic (quadgen)",
        meta={"ideal_gait": gait, "speed": speed, "stride_hz": stride_hz},
    )
