"""Build the gait dataset: labelled, split, optionally augmented segments of one robot at one fps.

:func:`build_dataset` turns clips into a :class:`~quadgen.data.dataset.GaitDataset`:

1. every clip is resampled to ``cfg.fps`` (default 30) when it is at another
   rate (:func:`quadgen.data.resample.resample`);
2. every frame is labelled by :func:`quadgen.data.gait.label_clip` and the clip
   is cut into runs of one label (a clip of a source in ``cfg.contact_fix.sources`` whose dominant
   label is in ``cfg.contact_fix.labels`` is first repaired and labelled again:
   :func:`quadgen.data.contact_fix.fix_ground_contact`); runs shorter than ``min_segment_s`` are
   dropped; a real tripod lifting the other front foot than
   ``cfg.tripod_lifted_foot`` is replaced by its left-right mirror;
3. runs of the paper's four gaits (gallop, tripod, trotting, pacing), with the
   runs of ``cfg.split_context_labels`` (trot, walk: they only shape the plan), are
   split train/test by :func:`quadgen.data.split.plan_split` (tail of each
   long run to test with a guard gap, short runs by a name hash, every gait
   gets test data, guard across neighbouring runs);
4. with ``cfg.augment.enabled``, synthetic tripods are added
   (:func:`quadgen.data.augment.synthetic_tripods`: a three-legged wave gait made
   kinematically, one clip per configured speed, in the split the config gives
   it); each is labelled like real data and its tripod runs are kept;
5. :class:`~quadgen.data.dataset.GaitDataset` holds the segments (MotionClips) per gait and split.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import torch

from quadgen.data.augment import synthetic_tripods
from quadgen.data.clip import ClipError, MotionClip
from quadgen.data.contact_fix import fix_ground_contact
from quadgen.data.dataset import DatasetConfig, GaitDataset, Segment
from quadgen.data.gait import (
    DATASET_GAITS,
    FOOT_NAMES,
    clip_contacts,
    dataset_gait,
    dominant_label,
    label_clip,
    segments_from_labels,
    source_group,
)
from quadgen.data.mirror import mirror_clip
from quadgen.data.resample import resample
from quadgen.data.split import SPLITS, LabelledRange, plan_split
from quadgen.vocabulary import STYLE_OF_LABEL


def build_dataset(clips: list[MotionClip], cfg: DatasetConfig | None = None) -> "GaitDataset":
    """Label, segment, split and (optionally) augment ``clips`` into a :class:`GaitDataset`."""
    cfg = cfg or DatasetConfig()
    unknown = [g for g in cfg.gaits if g not in DATASET_GAITS]
    if unknown:
        raise ValueError(f"DatasetConfig.gaits: unknown gait(s) {unknown}; known: {DATASET_GAITS}")
    if not clips:
        raise ValueError("build_dataset: no clips given")
    robots = sorted({c.robot for c in clips})
    if len(robots) != 1:
        by_robot = {r: [c.source or c.name for c in clips if c.robot == r][:3] for r in robots}
        raise ClipError(f"build_dataset: clips of several robots {by_robot}; a dataset is for one robot")
    names = Counter(c.name for c in clips)
    dup = [n for n, k in names.items() if k > 1]
    if dup:
        raise ClipError(f"build_dataset: clip names must be unique, repeated: {dup}")

    fps = float(cfg.fps)
    min_frames = max(2, int(round(cfg.min_segment_s * fps)))
    context_labels = set(cfg.split_context_labels)
    by_name: dict[str, MotionClip] = {}
    ranges: list[LabelledRange] = []
    report: dict[str, Any] = {"clips": {}, "augmentation": {"made": [], "rejected": []}}
    for clip in clips:
        c = clip if abs(clip.fps - fps) < 1e-9 else resample(clip, fps)
        labels = label_clip(c, cfg.gait)
        if (cfg.contact_fix.enabled and source_group(c) in cfg.contact_fix.sources
                and dominant_label(labels) in cfg.contact_fix.labels):
            c, fixed = fix_ground_contact(c, cfg.contact_fix)
            report.setdefault("contact_fix", []).append({k: v for k, v in fixed.items() if k != "config"})
            labels = label_clip(c, cfg.gait)
        mirrored = _mirror_tripod(c, labels, cfg)
        if mirrored is not None:
            report["mirrored"] = report.get("mirrored", []) + [{"clip": c.name, "as": mirrored.name}]
            c = mirrored
            labels = label_clip(c, cfg.gait)
        by_name[c.name] = c
        counts = Counter(labels)
        report["clips"][c.name] = {
            "source": c.source,
            "frames": c.num_frames,
            "dominant": dominant_label(labels),
            "label_frames": dict(sorted(counts.items())),
        }
        for s, e, label in segments_from_labels(labels):
            gait = dataset_gait(label)
            if e - s < min_frames:
                continue
            if (gait is not None and gait in cfg.gaits) or label in context_labels:
                ranges.append(LabelledRange(c.name, s, e, label))

    ensure = {lab for lab in STYLE_OF_LABEL if dataset_gait(lab) in cfg.gaits}
    parts = plan_split(ranges, cfg.split, ensure_labels=ensure)
    segments: list[Segment] = []
    for p in parts:
        if p.end - p.start < min_frames:  # a train piece shortened by the guard
            continue
        origin = by_name[p.origin]
        sub = origin.slice(p.start, p.end, name=f"{origin.name}[{p.start}:{p.end}]")
        sub.meta["gait_label"] = p.label
        gait = dataset_gait(p.label)
        if gait is not None and gait in cfg.gaits:
            segments.append(Segment(sub, gait, p.split, p.origin, p.start, p.end, p.rule))
    if cfg.augment.enabled and "tripod" in cfg.gaits:
        segments.extend(synthetic_tripods(robots[0], cfg, min_frames, report["augmentation"]))

    order = {g: i for i, g in enumerate(cfg.gaits)}
    segments.sort(key=lambda s: (order[s.gait], SPLITS.index(s.split), s.origin, s.start, s.synthetic_frames > 0))
    return GaitDataset(segments, cfg, robots[0], fps, report)


def lifted_front_foot(clip: MotionClip, cfg: DatasetConfig) -> str:
    """The front foot of a tripod clip with the lower contact fraction (FR or FL)."""
    duty = clip_contacts(clip, cfg.gait).to(torch.float64).mean(0)
    return FOOT_NAMES[int(duty[:2].argmin())]


def _mirror_tripod(clip: MotionClip, labels: list[str], cfg: DatasetConfig) -> MotionClip | None:
    """The clip's left-right mirror when it is a real tripod lifting the other front foot, else None."""
    want = cfg.tripod_lifted_foot
    if want is None or "tripod" not in cfg.gaits or dominant_label(labels) != "tripod":
        return None
    if bool(clip.synthetic.any()) or lifted_front_foot(clip, cfg) == want:
        return None
    other = {"FR": "FL", "FL": "FR", "RR": "RL", "RL": "RR"}[want]
    if lifted_front_foot(clip, cfg) != other:
        return None
    mirrored = mirror_clip(clip)
    mirrored.meta["source_group"] = source_group(clip)  # contacts are read with the source's rule
    return mirrored
