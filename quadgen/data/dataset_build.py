"""Build the gait dataset: labelled, split, optionally augmented segments of one robot at one fps.

:func:`build_dataset` turns clips into a :class:`~quadgen.data.dataset.GaitDataset`:

1. every clip is resampled to ``cfg.fps`` (default 30) when it is at another
   rate (:func:`quadgen.data.resample.resample`);
2. every frame is labelled by :func:`quadgen.data.gait.label_clip` and the clip
   is cut into runs of one label; runs shorter than ``min_segment_s`` are
   dropped; a real tripod lifting the other front foot than
   ``cfg.tripod_lifted_foot`` is replaced by its left-right mirror;
3. runs of the paper's four gaits (gallop, tripod, trotting, pacing), plus the
   runs used as augmentation sources (trot, walk) when augmentation is on, are
   split train/test by :func:`quadgen.data.split.plan_split` (tail of each
   long run to test with a guard gap, short runs by a name hash, every gait
   gets test data, guard across neighbouring runs);
4. with ``cfg.augment.enabled``, every split part of a trot or walk run of at
   least ``augment.min_source_s`` becomes a synthetic tripod
   (:func:`quadgen.data.augment.augment_tripod`); results whose support-toe IK
   residual exceeds ``augment.max_residual`` are rejected; the result is
   labelled like real data and its tripod runs are kept, in the split of the
   part they came from (so synthetic frames never mix train and test time);
5. :class:`~quadgen.data.dataset.GaitDataset` holds the segments (MotionClips) per gait and split.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from typing import Any

import torch

from quadgen.data.augment import augment_tripod
from quadgen.data.clip import ClipError, MotionClip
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
from quadgen.data.split import SPLITS, LabelledRange, SplitPart, plan_split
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
    aug_labels = set(cfg.augment.source_labels) if cfg.augment.enabled else set()
    by_name: dict[str, MotionClip] = {}
    ranges: list[LabelledRange] = []
    report: dict[str, Any] = {"clips": {}, "augmentation": {"made": [], "rejected": []}}
    for clip in clips:
        c = clip if abs(clip.fps - fps) < 1e-9 else resample(clip, fps)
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
            if (gait is not None and gait in cfg.gaits) or label in aug_labels:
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
        if (
            p.label in aug_labels
            and "tripod" in cfg.gaits
            and p.split in cfg.augment_splits
            and p.end - p.start >= int(round(cfg.augment.min_source_s * fps))
        ):
            segments.extend(_augment_part(sub, p, cfg, min_frames, report["augmentation"]))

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


def _augment_part(sub: MotionClip, p: SplitPart, cfg: DatasetConfig, min_frames: int, log: dict[str, Any]) -> list[Segment]:
    """Synthetic tripod from one split part; tries ``shift_fallbacks`` when the IK residual is too big."""
    aug = rep = None
    tried = []
    for frac in (cfg.augment.shift_fraction, *cfg.augment.shift_fallbacks):
        try:
            aug, rep = augment_tripod(sub, replace(cfg.augment, shift_fraction=frac))
        except ValueError as exc:
            log["rejected"].append({"source": sub.name, "reason": str(exc)})
            return []
        tried.append((frac, rep["support_residual_max_m"]))
        if rep["support_residual_max_m"] <= cfg.augment.max_residual:
            break
    else:
        log["rejected"].append({
            "source": sub.name,
            "reason": "support IK residual above {} m at every shift fraction: {}".format(
                cfg.augment.max_residual, ", ".join(f"{f:g} -> {r:.4f} m" for f, r in tried)),
        })
        return []
    out: list[Segment] = []
    labels = label_clip(aug, cfg.gait)
    kept = 0
    for s, e, label in segments_from_labels(labels):
        if label != "tripod" or e - s < min_frames:
            continue
        piece = aug.slice(s, e, name=f"{aug.name}[{s}:{e}]")
        piece.meta["gait_label"] = "tripod"
        out.append(Segment(piece, "tripod", p.split, p.origin, p.start + s, p.start + e, f"augmented:{p.rule}"))
        kept += e - s
    log["made"].append({
        "source": sub.name,
        "split": p.split,
        "frames": aug.num_frames,
        "tripod_frames_kept": kept,
        "shift_fraction": rep["shift_fraction"],
        "support_residual_max_m": rep["support_residual_max_m"],
        "held_lift_mean_m": rep["held_lift_mean_m"],
    })
    return out

