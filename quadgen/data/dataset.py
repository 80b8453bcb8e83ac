"""The gait dataset: labelled, split, optionally augmented segments of one robot at one fps.

:func:`build_dataset` turns clips into a :class:`GaitDataset`:

1. every clip is resampled to ``cfg.fps`` (default 30) when it is at another
   rate (:func:`quadgen.data.resample.resample`);
2. every frame is labelled by :func:`quadgen.data.gait.label_clip` and the clip
   is cut into runs of one label; runs shorter than ``min_segment_s`` are
   dropped;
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
5. :class:`GaitDataset` holds the segments (MotionClips) per gait and split.

Seconds in the manifest are ``frames / fps`` (so they add up), and
synthetic frames are counted apart from real ones.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from quadgen.data.augment import TripodAugmentConfig, augment_tripod
from quadgen.data.clip import ClipError, MotionClip
from quadgen.data.formats import BINARY_SUFFIX, read_binary, to_jsonable, write_binary
from quadgen.data.gait import (
    DATASET_GAITS,
    FOOT_NAMES,
    GaitConfig,
    clip_contacts,
    dataset_gait,
    dominant_label,
    label_clip,
    segments_from_labels,
    source_group,
)
from quadgen.data.mirror import mirror_clip
from quadgen.data.resample import resample
from quadgen.data.split import SPLITS, TEST, TRAIN, LabelledRange, SplitConfig, plan_split
from quadgen.utils import rotations as rot
from quadgen.utils.io import atomic_dir, atomic_path, atomic_write_json, read_json_document
from quadgen.vocabulary import STYLE_OF_LABEL

DATASET_FORMAT = "quadgen.gait_dataset"
DATASET_VERSION = 1


# ------------------------------------------------------------------ config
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

    def __post_init__(self) -> None:
        if self.tripod_lifted_foot is not None and self.tripod_lifted_foot not in FOOT_NAMES:
            raise ValueError(f"dataset.tripod_lifted_foot must be one of {FOOT_NAMES} or null, "
                             f"got {self.tripod_lifted_foot!r}")
        if self.tripod_lifted_foot is not None and self.augment.enabled \
                and self.augment.lifted_foot != self.tripod_lifted_foot:
            raise ValueError(f"dataset.tripod_lifted_foot {self.tripod_lifted_foot!r} and augment.lifted_foot "
                             f"{self.augment.lifted_foot!r} differ: real and synthetic tripods would lift other feet")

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
        known = {"gaits", "min_segment_s", "augment_splits", "tripod_lifted_foot"}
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
        )


@dataclass
class Segment:
    """A contiguous piece of one origin clip, of one gait, in one split."""

    clip: MotionClip
    gait: str
    split: str
    origin: str  # name of the clip it was cut from (at the dataset fps)
    start: int  # frame range in the origin clip
    end: int
    rule: str = ""  # why it is in its split (see quadgen.data.split)

    @property
    def num_frames(self) -> int:
        return self.clip.num_frames

    @property
    def source(self) -> str:
        return source_group(self.clip)

    @property
    def synthetic_frames(self) -> int:
        return int(self.clip.synthetic.sum())


# ----------------------------------------------------------------- builder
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


def _augment_part(sub: MotionClip, p, cfg: DatasetConfig, min_frames: int, log: dict[str, Any]) -> list[Segment]:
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


# ----------------------------------------------------------------- dataset
class GaitDataset:
    """Segments per gait and split, all of one robot at one fps."""

    def __init__(
        self,
        segments: list[Segment],
        config: DatasetConfig,
        robot: str,
        fps: float,
        report: dict[str, Any] | None = None,
    ) -> None:
        self.segments = list(segments)
        self.config = config
        self.robot = robot
        self.fps = float(fps)
        self.report = report or {}
        #: the folder this dataset was loaded from or saved to (None: built in memory only)
        self.path: Path | None = None
        for s in self.segments:
            if s.clip.robot != robot or abs(s.clip.fps - self.fps) > 1e-6:
                raise ClipError(f"{s.clip.name}: robot {s.clip.robot} at {s.clip.fps} fps in a {robot} dataset at {fps}")

    # ------------------------------------------------------------ access
    @property
    def gaits(self) -> tuple[str, ...]:
        return tuple(self.config.gaits)

    @property
    def sources(self) -> list[str]:
        return sorted({s.source for s in self.segments})

    @property
    def num_frames(self) -> int:
        return sum(s.num_frames for s in self.segments)

    def segments_for(self, gait: str | None = None, split: str | None = None) -> list[Segment]:
        if gait is not None and gait not in self.gaits:
            raise KeyError(f"unknown gait {gait!r}; this dataset has {self.gaits}")
        if split is not None and split not in SPLITS:
            raise KeyError(f"unknown split {split!r}; expected one of {SPLITS}")
        return [s for s in self.segments if (gait is None or s.gait == gait) and (split is None or s.split == split)]

    def clips(self, gait: str, split: str) -> list[MotionClip]:
        return [s.clip for s in self.segments_for(gait, split)]

    def __repr__(self) -> str:
        counts = {g: {sp: sum(s.num_frames for s in self.segments_for(g, sp)) for sp in SPLITS} for g in self.gaits}
        return f"GaitDataset(robot={self.robot!r}, fps={self.fps}, segments={len(self.segments)}, frames={counts})"

    # ----------------------------------------------------------- windows
    def windows(
        self,
        gait: str | None = None,
        split: str = TRAIN,
        length: int = 61,
        stride: int = 1,
        include_synthetic: bool = True,
        dtype: torch.dtype = torch.float64,
    ) -> dict[str, Tensor]:
        """All windows of ``length`` frames every ``stride`` frames, stacked.

        Returns ``root_pos`` (N, L, 3), ``root_quat`` (N, L, 4) wxyz,
        ``joint_pos`` (N, L, 12), ``joint_vel`` (N, L, 12) (central differences
        within each segment), ``synthetic`` (N, L) bool, and (N,) long tensors
        ``gait`` (index into :attr:`gaits`), ``segment`` (index into
        :attr:`segments`), ``source`` (index into :attr:`sources`) and
        ``start`` (first frame within the segment). Segments shorter than
        ``length`` give no window.
        """
        if length < 1 or stride < 1:
            raise ValueError(f"windows: length and stride must be >= 1, got {length}, {stride}")
        sources = self.sources
        out: dict[str, list[Tensor]] = {k: [] for k in (
            "root_pos", "root_quat", "joint_pos", "joint_vel", "synthetic", "gait", "segment", "source", "start")}
        for idx, seg in enumerate(self.segments):
            if (gait is not None and seg.gait != gait) or seg.split != split or seg.num_frames < length:
                continue
            c = seg.clip
            if not include_synthetic and bool(c.synthetic.any()):
                continue
            for key, x in (("root_pos", c.root_pos), ("root_quat", c.root_quat),
                           ("joint_pos", c.joint_pos), ("joint_vel", c.joint_vel)):
                out[key].append(x.unfold(0, length, stride).transpose(1, 2).to(dtype))
            w = out["root_pos"][-1].shape[0]
            out["synthetic"].append(c.synthetic.unfold(0, length, stride))
            out["gait"].append(torch.full((w,), self.gaits.index(seg.gait), dtype=torch.long))
            out["segment"].append(torch.full((w,), idx, dtype=torch.long))
            out["source"].append(torch.full((w,), sources.index(seg.source), dtype=torch.long))
            out["start"].append(torch.arange(w, dtype=torch.long) * stride)
        dims = {"root_pos": 3, "root_quat": 4, "joint_pos": 12, "joint_vel": 12}
        result: dict[str, Tensor] = {}
        for key, xs in out.items():
            if xs:
                result[key] = torch.cat(xs, dim=0)
            elif key in dims:
                result[key] = torch.zeros((0, length, dims[key]), dtype=dtype)
            elif key == "synthetic":
                result[key] = torch.zeros((0, length), dtype=torch.bool)
            else:
                result[key] = torch.zeros((0,), dtype=torch.long)
        return result

    # ---------------------------------------------------------- manifest
    def content_hash(self) -> str:
        """SHA-256 over the segments' identity and state tensors, in order."""
        h = hashlib.sha256()
        h.update(f"{DATASET_FORMAT}/{DATASET_VERSION}/{self.robot}/{self.fps!r}".encode())
        for s in self.segments:
            h.update(json.dumps([s.clip.name, s.gait, s.split, s.origin, s.start, s.end]).encode())
            for t in (s.clip.root_pos, s.clip.root_quat, s.clip.joint_pos):
                h.update(np.ascontiguousarray(t.detach().cpu().numpy().astype(np.float64)).tobytes())
            h.update(np.ascontiguousarray(s.clip.synthetic.cpu().numpy().astype(np.bool_)).tobytes())
        return h.hexdigest()

    def _frames(self, n: int) -> dict[str, float]:
        return {"frames": int(n), "seconds": round(n / self.fps, 6)}

    def manifest(self) -> dict[str, Any]:
        """Frames and seconds per gait, split and source (synthetic apart), speed ranges, config, hash."""
        gaits: dict[str, Any] = {}
        total_real = total_syn = 0
        for g in self.gaits:
            entry: dict[str, Any] = {}
            for sp in SPLITS:
                segs = self.segments_for(g, sp)
                real_by: Counter[str] = Counter()
                syn_by: Counter[str] = Counter()
                for s in segs:
                    syn = s.synthetic_frames
                    real_by[s.source] += s.num_frames - syn
                    syn_by[s.source] += syn
                real = sum(real_by.values())
                syn = sum(syn_by.values())
                total_real += real
                total_syn += syn
                entry[sp] = {
                    "segments": len(segs),
                    **self._frames(real + syn),
                    "real": {**self._frames(real),
                             "by_source": {k: self._frames(v) for k, v in sorted(real_by.items()) if v}},
                    "synthetic": {**self._frames(syn),
                                  "by_source": {k: self._frames(v) for k, v in sorted(syn_by.items()) if v}},
                }
            entry["speed"] = _speed_stats([s.clip for s in self.segments_for(g)])
            entry["speed_real"] = _speed_stats([s.clip for s in self.segments_for(g)], real_only=True)
            gaits[g] = entry

        return to_jsonable({
            "format": DATASET_FORMAT,
            "version": DATASET_VERSION,
            "robot": self.robot,
            "fps": self.fps,
            "content_hash": self.content_hash(),
            "totals": {
                "segments": len(self.segments),
                **self._frames(total_real + total_syn),
                "real": self._frames(total_real),
                "synthetic": self._frames(total_syn),
            },
            "sources": self.sources,
            "gaits": gaits,
            "config": self.config.to_dict(),
        })

    def write_manifest(self, path: str | Path) -> Path:
        """Write :meth:`manifest` as JSON, atomically."""
        return atomic_write_json(path, self.manifest())

    # --------------------------------------------------------- save/load
    def save(self, path: str | Path) -> Path:
        """Write the dataset folder atomically: segments/*.qclip.npz, index.json, manifest.json."""
        final = Path(path)
        manifest = self.manifest()
        entries = []
        with atomic_dir(final) as tmp:
            (tmp / "segments").mkdir()
            for i, s in enumerate(self.segments):
                rel = f"segments/{i:05d}_{s.gait}_{s.split}{BINARY_SUFFIX}"
                write_binary(s.clip, tmp / rel)
                entries.append({
                    "file": rel, "name": s.clip.name, "gait": s.gait, "split": s.split, "origin": s.origin,
                    "start": s.start, "end": s.end, "rule": s.rule, "frames": s.num_frames,
                    "synthetic_frames": s.synthetic_frames, "source": s.source,
                })
            index = {
                "format": DATASET_FORMAT,
                "version": DATASET_VERSION,
                "robot": self.robot,
                "fps": self.fps,
                "content_hash": manifest["content_hash"],
                "config": self.config.to_dict(),
                "report": to_jsonable(self.report),
                "segments": entries,
            }
            atomic_write_json(tmp / "index.json", index, fsync=False)
            atomic_write_json(tmp / "manifest.json", manifest, fsync=False)
        return final

    @classmethod
    def load(cls, path: str | Path) -> "GaitDataset":
        root = Path(path)
        index_path = root / "index.json"
        index = read_json_document(index_path, DATASET_FORMAT, DATASET_VERSION, missing_hint="no dataset index here")
        segments = []
        for e in index["segments"]:
            clip = read_binary(root / e["file"])
            segments.append(Segment(clip, e["gait"], e["split"], e["origin"], int(e["start"]), int(e["end"]), e.get("rule", "")))
        ds = cls(segments, DatasetConfig.from_dict(index["config"]), index["robot"], float(index["fps"]), index.get("report"))
        got = ds.content_hash()
        if got != index["content_hash"]:
            raise ValueError(f"{index_path}: field 'content_hash' is {index['content_hash']}, but the segments hash to {got}")
        ds.path = root.resolve()
        return ds

    # ------------------------------------------------------------ figures
    def plot_gait_diagrams(self, out_dir: str | Path, split: str | None = None, seconds: float = 3.0) -> dict[str, Path]:
        """One contact diagram per gait (its longest real segment, else its longest), ``<gait>.png``."""
        out: dict[str, Path] = {}
        for g in self.gaits:
            segs = self.segments_for(g, split)
            if not segs:
                continue
            seg = max(segs, key=lambda s: (s.synthetic_frames == 0, s.num_frames))
            n = min(seg.num_frames, max(2, int(round(seconds * self.fps))))
            clip = seg.clip.slice(0, n, name=seg.clip.name)
            contacts = clip_contacts(clip, self.config.gait)
            title = f"{g}: {seg.clip.name} ({seg.split}{', synthetic' if seg.synthetic_frames else ''})"
            out[g] = plot_gait_diagram(clip, contacts, Path(out_dir) / f"{g}.png", title=title)
        return out


def _speed_stats(clips: list[MotionClip], real_only: bool = False) -> dict[str, Any] | None:
    """Forward/lateral speed in the heading frame and yaw rate over all frames of ``clips``."""
    fwd, lat, yaw_rate = [], [], []
    for c in clips:
        keep = ~c.synthetic if real_only else torch.ones(c.num_frames, dtype=torch.bool)
        if not keep.any():
            continue
        q_yaw = rot.yaw_quaternion(rot.yaw_of(c.root_quat))
        v = rot.rotate_inverse(q_yaw, c.root_lin_vel_world)
        w = rot.angular_velocity(c.root_quat, c.dt, frame="world")[:, 2]
        fwd.append(v[keep, 0])
        lat.append(v[keep, 1])
        yaw_rate.append(w[keep])
    if not fwd:
        return None
    f, l, y = torch.cat(fwd), torch.cat(lat), torch.cat(yaw_rate)

    def r(x: Tensor) -> float:
        return round(float(x), 4)

    return {
        "frames": int(f.numel()),
        "forward_mps": {"min": r(f.min()), "median": r(f.median()), "max": r(f.max())},
        "lateral_mps": {"min": r(l.min()), "max": r(l.max())},
        "yaw_rate_rps": {"min": r(y.min()), "max": r(y.max())},
    }


# ------------------------------------------------------------------ figure
def plot_gait_diagram(clip: MotionClip, contacts: Tensor, path: str | Path, title: str | None = None) -> Path:
    """Gait phase diagram: rows FR, FL, RR, RL top to bottom, black bars while in contact.

    Rendered with matplotlib's Agg canvas (no display, no global backend
    switch) and written atomically. Returns the path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    contacts = torch.as_tensor(contacts, dtype=torch.bool)
    if contacts.dim() != 2 or contacts.shape[1] != 4:
        raise ValueError(f"{clip.name}: contacts must be (T, 4), got {tuple(contacts.shape)}")
    T = contacts.shape[0]
    dt = 1.0 / clip.fps
    fig = Figure(figsize=(8, 2.2), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for row, foot in enumerate(FOOT_NAMES):
        c = contacts[:, row]
        m = torch.cat([torch.tensor([False]), c, torch.tensor([False])])
        change = (m[1:] != m[:-1]).nonzero().view(-1).tolist()
        bars = [(s * dt, (e - s) * dt) for s, e in zip(change[0::2], change[1::2])]
        y = 3 - row
        ax.broken_barh(bars, (y - 0.4, 0.8), facecolors="black")
    ax.set_yticks([3, 2, 1, 0])
    ax.set_yticklabels(list(FOOT_NAMES))
    ax.set_ylim(-0.6, 3.6)
    ax.set_xlim(0, T * dt)
    ax.set_xlabel("time (s)")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    final = Path(path)
    with atomic_path(final) as tmp:
        fig.savefig(tmp, format=final.suffix.lstrip(".") or "png")
    return final
