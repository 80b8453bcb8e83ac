"""Deterministic train/test split of labelled segments, with no time overlap.

The rule
========
Input: labelled segments, each a frame range ``[start, end)`` of an *origin*
clip (the clip it was cut from) with a gait label. Let ``W`` =
``window_frames`` (the longest training window), guard ``G`` =
``guard_frames`` (default ``W``) and minimum part ``M`` = ``min_part_frames``
(default ``W``).

1. **Long segment** (``n >= 2 M + G`` frames): the last
   ``n_test = max(ceil(test_fraction * n), M)`` frames go to test, the first
   ``n - n_test - G`` (at least ``M``) to train; the ``G`` frames between them
   are dropped, so no window of length <= ``G + 1`` can span both sides.
   With ``validation_fraction > 0`` and ``n >= 3 M + 2 G``, the end of the
   train head (``n_val = max(ceil(validation_fraction * n), M)`` frames, after
   another guard of ``G``) goes to validation instead: train | G | val | G | test.
2. **Short segment**: the whole segment goes to one side, test when
   ``h < test_fraction`` where ``h`` in [0, 1) is the SHA-256 of
   ``salt/origin[start:end]`` read as a fraction, validation when
   ``test_fraction <= h < test_fraction + validation_fraction``; else train.
3. **Every gait gets test data**: if a gait ends with no test frames, one of
   its short segments moves to test: among those holding at least one window
   (``n >= W``) if there are any, the one with the smallest ``h`` (also when it
   is the gait's only data: evaluation data is the priority; augmentation can
   refill training). If a gait then has no train frames but two or more short
   segments, the last candidate in the same order moves back to train.
4. **Guard across segments**: segments of one origin clip are neighbours in
   time, so after 1-3 every train frame closer than ``G`` frames to a test
   frame *of the same origin* is dropped as well (the train range may be cut
   in two or vanish). After this no train frame lies within ``G`` frames of a
   test frame of its origin clip.

5. **Every gait gets validation windows** (with ``validation_window_frames``
   ``V > 0``): after 1-4, for each label of ``ensure_labels`` whose
   validation parts hold no ``V``-frame window, validation is taken from its
   *train* parts, longest first, until it has
   ``max(V, ceil(validation_gait_fraction * train frames))`` frames: the tail
   of a part goes to validation when the part keeps a head of at least
   ``validation_min_train_frames`` before a guard of
   ``validation_guard_frames`` (a gait with one take still gets windows); a
   part too short to cut moves whole (take level) when the label keeps at
   least ``validation_min_train_frames`` train frames in another part. Every
   validation part has at least ``V`` frames, so it holds a window of every
   evaluated length. Validation only ever comes out of train frames that
   rule 4 already kept ``G`` frames away from test: no validation window
   overlaps (or comes near) a test window, and the test split is exactly the
   one without rule 5.

Nothing is random: the same inputs and config give the same split.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any

import torch


from quadgen.data.config import HELD_OUT, SPLITS, TEST, TRAIN, VAL  # noqa: F401 (the split names, importable from here too)
from quadgen.data.config import (  # noqa: F401 (moved to quadgen.data.config; importable from here too)
    SplitConfig,
)


@dataclass(frozen=True)
class LabelledRange:
    """A labelled frame range ``[start, end)`` of the origin clip ``origin``."""

    origin: str
    start: int
    end: int
    label: str

    @property
    def num_frames(self) -> int:
        return self.end - self.start

    @property
    def key(self) -> str:
        return f"{self.origin}[{self.start}:{self.end}]"


@dataclass(frozen=True)
class SplitPart:
    """A piece of a :class:`LabelledRange` assigned to a split; ``rule`` says why."""

    origin: str
    start: int
    end: int
    label: str
    split: str
    rule: str  # 'tail', 'middle', 'head', 'hash', 'gait-test', 'gait-train'
    segment: str  # key of the LabelledRange it came from


def name_hash(text: str, salt: str = "") -> float:
    """Deterministic fraction in [0, 1) from SHA-256 of ``salt/text``."""
    digest = hashlib.sha256(f"{salt}/{text}".encode("utf-8")).digest()
    return int.from_bytes(digest[:8], "big") / 2.0**64


def split_range_with_validation(n: int, cfg: SplitConfig) -> tuple[int, int, int, int] | None:
    """For a segment of ``n`` frames: (train_end, val_start, val_end, test_start), or None when
    it is too short to hold train, validation and test parts (or no validation is asked for)."""
    M, G = cfg.min_part, cfg.guard
    if cfg.validation_fraction <= 0.0 or n < 3 * M + 2 * G:
        return None
    n_test = max(int(math.ceil(cfg.test_fraction * n)), M)
    n_val = max(int(math.ceil(cfg.validation_fraction * n)), M)
    n_train = n - n_test - n_val - 2 * G
    if n_train < M:
        return None
    test_start = n - n_test
    val_end = test_start - G
    return n_train, val_end - n_val, val_end, test_start


def split_range(n: int, cfg: SplitConfig) -> tuple[int, int] | None:
    """For a segment of ``n`` frames: (train_end, test_start), or None when it is short."""
    M, G = cfg.min_part, cfg.guard
    if n < 2 * M + G:
        return None
    n_test = max(int(math.ceil(cfg.test_fraction * n)), M)
    n_train = n - n_test - G
    if n_train < M:
        n_train = M
        n_test = n - G - M
    return n_train, n - n_test


def plan_split(
    ranges: list[LabelledRange], cfg: SplitConfig | None = None, ensure_labels: set[str] | None = None
) -> list[SplitPart]:
    """Assign every range (or its head and tail) to train or test by the module's rule.

    ``ensure_labels``: the labels that rule 3 applies to (None: all).
    """
    cfg = cfg or SplitConfig()
    ranges = sorted(ranges, key=lambda r: (r.origin, r.start, r.end, r.label))
    # decisions: per range, list of (start, end, split, rule)
    decisions: dict[str, list[list[Any]]] = {}
    short: dict[str, list[tuple[float, LabelledRange]]] = {}
    for r in ranges:
        cut = split_range(r.num_frames, cfg)
        cut3 = split_range_with_validation(r.num_frames, cfg)
        if cut3 is not None:
            train_end, val_start, val_end, test_start = cut3
            decisions[r.key] = [
                [r.start, r.start + train_end, TRAIN, "head"],
                [r.start + val_start, r.start + val_end, VAL, "middle"],
                [r.start + test_start, r.end, TEST, "tail"],
            ]
        elif cut is None:
            h = name_hash(r.key, cfg.salt)
            side = TEST if h < cfg.test_fraction else VAL if h < cfg.test_fraction + cfg.validation_fraction else TRAIN
            decisions[r.key] = [[r.start, r.end, side, "hash"]]
            short.setdefault(r.label, []).append((h, r))
        else:
            train_end, test_start = cut
            decisions[r.key] = [
                [r.start, r.start + train_end, TRAIN, "head"],
                [r.start + test_start, r.end, TEST, "tail"],
            ]

    # every gait gets test data (and train data where it can)
    for label in sorted({r.label for r in ranges}):
        if ensure_labels is not None and label not in ensure_labels:
            continue
        mine = [r for r in ranges if r.label == label]
        splits = {d[2] for r in mine for d in decisions[r.key]}
        # segments that hold a whole window first, then by hash
        cands = sorted(short.get(label, []), key=lambda hr: (hr[1].num_frames < cfg.window_frames, hr[0], hr[1].key))
        if TEST not in splits and cands:
            _h, r = cands[0]
            decisions[r.key][0][2:] = [TEST, "gait-test"]
            cands = cands[1:]
        splits = {d[2] for r in mine for d in decisions[r.key]}
        if TRAIN not in splits and cands:
            _h, r = cands[-1]
            decisions[r.key][0][2:] = [TRAIN, "gait-train"]

    # guard across the segments of one origin clip
    parts: list[SplitPart] = []
    G = cfg.guard
    by_origin: dict[str, list[LabelledRange]] = {}
    for r in ranges:
        by_origin.setdefault(r.origin, []).append(r)
    for origin, rs in by_origin.items():
        end = max(r.end for r in rs)
        test_mask = torch.zeros(end, dtype=torch.bool)  # every held-out frame: test and validation
        for r in rs:
            for s, e, split, _rule in decisions[r.key]:
                if split in HELD_OUT:
                    test_mask[s:e] = True
        if G > 0 and test_mask.any():
            near = torch.nn.functional.max_pool1d(
                test_mask.to(torch.float32).view(1, 1, -1), 2 * G + 1, stride=1, padding=G
            ).view(-1) > 0
        else:
            near = test_mask
        for r in rs:
            for s, e, split, rule in decisions[r.key]:
                if split in HELD_OUT:
                    parts.append(SplitPart(origin, s, e, r.label, split, rule, r.key))
                    continue
                keep = ~near[s:e]
                for a, b in _runs(keep):
                    parts.append(SplitPart(origin, s + a, s + b, r.label, TRAIN, rule, r.key))
    if cfg.validation_window_frames > 0:
        labels = sorted({r.label for r in ranges} if ensure_labels is None else set(ensure_labels))
        for label in labels:
            parts = validation_for_label(parts, label, cfg)
    parts.sort(key=lambda p: (p.origin, p.start, p.end))
    return parts


def validation_for_label(parts: list[SplitPart], label: str, cfg: SplitConfig) -> list[SplitPart]:
    """Rule 5 for one label: carve validation parts of at least ``validation_window_frames`` from its train parts."""
    V, G, keep = cfg.validation_window_frames, cfg.validation_guard_frames, cfg.validation_min_train_frames
    mine = [p for p in parts if p.label == label]
    if any(p.split == VAL and p.end - p.start >= V for p in mine):
        return parts
    train = sorted((p for p in mine if p.split == TRAIN), key=lambda p: (-(p.end - p.start), p.origin, p.start))
    train_frames = sum(p.end - p.start for p in train)
    need = max(V, int(math.ceil(cfg.validation_gait_fraction * train_frames)))
    replaced: dict[SplitPart, list[SplitPart]] = {}
    for p in train:
        if need <= 0:
            break
        n = p.end - p.start
        cut = min(max(need, V), n - G - keep)
        if cut >= V:  # the tail to validation, the head stays in train
            head = SplitPart(p.origin, p.start, p.end - cut - G, p.label, TRAIN, p.rule, p.segment)
            tail = SplitPart(p.origin, p.end - cut, p.end, p.label, VAL, "gait-val", p.segment)
            replaced[p] = [head, tail]
            need -= cut
            continue
        left = [q for q in train if q is not p and q not in replaced]
        if n >= V and any(q.end - q.start >= keep for q in left):  # the whole take to validation
            replaced[p] = [SplitPart(p.origin, p.start, p.end, p.label, VAL, "gait-val", p.segment)]
            need -= n
    if not replaced:
        return parts
    out: list[SplitPart] = []
    for p in parts:
        out.extend(replaced.get(p, [p]))
    return out


def _runs(mask: torch.Tensor) -> list[tuple[int, int]]:
    """[start, end) of the runs of True in a 1-D bool tensor."""
    if mask.numel() == 0:
        return []
    m = torch.cat([torch.tensor([False]), mask.to(torch.bool), torch.tensor([False])])
    change = (m[1:] != m[:-1]).nonzero().view(-1).tolist()
    return list(zip(change[0::2], change[1::2]))


def min_train_test_gap(parts: list[SplitPart], held_out: str = TEST) -> int | None:
    """Smallest number of frames between a train frame and a ``held_out`` (test or val) frame of the
    same origin (None: no pair)."""
    best: int | None = None
    by_origin: dict[str, list[SplitPart]] = {}
    for p in parts:
        by_origin.setdefault(p.origin, []).append(p)
    for ps in by_origin.values():
        for a in ps:
            if a.split != TRAIN:
                continue
            for b in ps:
                if b.split != held_out:
                    continue
                if a.end <= b.start:
                    gap = b.start - a.end
                elif b.end <= a.start:
                    gap = a.start - b.end
                else:
                    gap = -1  # overlap
                best = gap if best is None else min(best, gap)
    return best
