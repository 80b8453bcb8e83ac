"""Synthetic tripod augmentation: the dataset's tripod clips made by :mod:`quadgen.data.tripod_synthesis`.

Real tripod data is one 1.6 s AlienGo clip, so the dataset builder adds synthetic ones (switch:
``TripodAugmentConfig.enabled``). Earlier versions re-solved trot and walk segments with one leg
held up; those kept the source's two-beat timing, so one or two feet were down most of the time
and the trunk was rarely over the support triangle (issue 21). Now every clip walks a three-legged
wave gait of its own (the method and its sources: :mod:`quadgen.data.tripod_synthesis`).

:func:`synthetic_tripods` makes one clip per entry of :func:`~quadgen.data.tripod_synthesis.synthetic_tripod_plan`
that falls in ``DatasetConfig.augment_splits``, labels it like real data and keeps its tripod runs
as segments of that split. Every frame is marked synthetic, so ``manifest.json`` counts them apart.
"""

from __future__ import annotations

from typing import Any

from quadgen.data.config import DatasetConfig, TripodAugmentConfig
from quadgen.data.dataset import Segment
from quadgen.data.gait import label_clip, segments_from_labels
from quadgen.data.tripod_synthesis import synthesize_tripod, synthetic_tripod_plan

__all__ = ["TripodAugmentConfig", "synthetic_tripods"]


def synthetic_tripods(robot: str, cfg: DatasetConfig, min_frames: int, log: dict[str, Any]) -> list[Segment]:
    """The synthetic tripod segments of a dataset of ``robot``; ``log`` (``made``/``rejected`` lists) records each clip."""
    out: list[Segment] = []
    for split, speed, yaw_rate in synthetic_tripod_plan(cfg.augment):
        if split not in cfg.augment_splits:
            continue
        clip, rep = synthesize_tripod(robot, speed, yaw_rate, cfg.augment, fps=cfg.fps)
        labels = label_clip(clip, cfg.gait)
        kept = 0
        for s, e, label in segments_from_labels(labels):
            if label != "tripod" or e - s < min_frames:
                continue
            piece = clip.slice(s, e, name=f"{clip.name}[{s}:{e}]")
            piece.meta["gait_label"] = "tripod"
            out.append(Segment(piece, "tripod", split, clip.name, s, e, "synthetic:tripod_wave"))
            kept += e - s
        entry = {"clip": clip.name, "split": split, "speed_mps": speed, "yaw_rate_radps": yaw_rate,
                 "frames": clip.num_frames, "tripod_frames_kept": kept, "stride_hz": rep["stride_hz"],
                 "ik_residual_max_m": rep["ik_residual_max_m"]}
        (log["made"] if kept else log["rejected"]).append(
            entry if kept else {**entry, "reason": "the gait labeller found no tripod run"})
    return out
