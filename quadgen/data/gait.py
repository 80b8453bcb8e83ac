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

The window features are computed in :mod:`quadgen.data.footfall`; the ideal footfall pattern of
each label, and kinematic clips walking it, are in :mod:`quadgen.data.ideal_gaits`.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import NamedTuple

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.footfall import smooth_contacts, window_features, window_scores, window_starts
from quadgen.data.ideal_gaits import IDEAL_PATTERNS, ideal_clip, ideal_contacts
from quadgen.robots.zoo import ROBOTS, robot_of_folder
from quadgen.vocabulary import FOOT_NAMES, GAIT_LABELS, STYLE_OF_LABEL
from quadgen.data.config import (  # noqa: F401 (moved to quadgen.data.config; importable from here too)
    ContactConfig,
    DATASET_GAITS,
    GaitConfig,
)

__all__ = [
    # the rule and its settings
    "ContactConfig", "GaitConfig", "WindowLabel", "classify_features",
    "LABELS", "DATASET_GAITS", "GAIT_MAP", "FOOT_NAMES", "dataset_gait",
    # contacts of a clip
    "ROBOT_CONTACT", "SOURCE_CONTACT", "KNOWN_SOURCES", "source_group", "contact_config_for",
    "contact_ground", "clip_contacts", "tucked_feet", "clip_speed",
    # labelling
    "label_windows", "label_frames", "label_clip", "dominant_label", "clip_gait", "segments_from_labels",
    # the footfall features (quadgen.data.footfall) and ideal patterns (quadgen.data.ideal_gaits) the rule
    # is defined and tested with, importable from here too
    "smooth_contacts", "window_starts", "window_features", "IDEAL_PATTERNS", "ideal_contacts", "ideal_clip",
]

LABELS = GAIT_LABELS
GAIT_MAP = STYLE_OF_LABEL


def dataset_gait(label: str) -> str | None:
    """Map a raw label (trot, pace, gallop, tripod, ...) to the paper's gait name, or None."""
    if label in DATASET_GAITS:
        return label
    return GAIT_MAP.get(label)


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


class WindowLabel(NamedTuple):
    start: int  # first frame
    end: int  # one past the last frame
    label: str
    scores: dict[str, float]


# ----------------------------------------------------------------- contacts
def contact_ground(clip: "MotionClip", cfg: ContactConfig | None = None) -> Tensor:
    """The ground height (m) a contact rule measures toe heights from, broadcastable to (T, 4):
    0 (``'zero'``), one level per clip (``'clip'``) or one per foot (``'foot'``); see :class:`ContactConfig`."""
    if cfg is None:
        cfg = contact_config_for(clip.robot, source_group(clip))
    height = clip.foot_height
    if cfg.ground == "clip":
        return torch.quantile(height.min(dim=1).values, cfg.ground_quantile).reshape(1, 1)
    if cfg.ground == "foot":
        return torch.quantile(height, cfg.ground_quantile, dim=0, keepdim=True)
    return height.new_zeros(1, 1)


def clip_contacts(clip: "MotionClip", cfg: ContactConfig | GaitConfig | None = None) -> Tensor:
    """(T, 4) bool contacts of a clip; thresholds per source/robot unless ``cfg`` sets them."""
    if isinstance(cfg, GaitConfig):
        cfg = cfg.contact
    if cfg is None:
        cfg = contact_config_for(clip.robot, source_group(clip))
    height = clip.foot_height - contact_ground(clip, cfg)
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


def _smooth_frames(cfg: GaitConfig, fps: float) -> int:
    n = int(round(cfg.smooth_s * fps))
    if n <= 1:
        return 1
    return n if n % 2 == 1 else n + 1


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
        WindowLabel(s, s + length, LABELS[int(labels[w])], window_scores(feats, w)) for w, s in enumerate(starts)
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


