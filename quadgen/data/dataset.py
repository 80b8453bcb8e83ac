"""The gait dataset: labelled, split, optionally augmented segments of one robot at one fps.

:class:`GaitDataset` holds the segments (MotionClips) per gait and split, cuts them into
windows, and writes and reads its folder (``segments/*.qclip.npz``, ``index.json``,
``manifest.json``); :func:`quadgen.data.dataset_build.build_dataset` makes one from clips, and
:mod:`quadgen.data.gait_diagram` draws its gait diagrams.

Seconds in the manifest are ``frames / fps`` (so they add up), and
synthetic frames are counted apart from real ones.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from quadgen.data.clip import ClipError, MotionClip
from quadgen.data.formats import BINARY_SUFFIX, read_binary, to_jsonable, write_binary
from quadgen.data.gait import source_group
from quadgen.data.feasibility.config import FeasibilityConfig
from quadgen.data.split import SPLITS, TEST, TRAIN, VAL
from quadgen.utils import rotations as rot
from quadgen.utils.io import atomic_dir, atomic_write_json, read_json_document
from quadgen.data.config import (  # noqa: F401 (moved to quadgen.data.config; importable from here too)
    DatasetConfig,
)

DATASET_FORMAT = "quadgen.gait_dataset"
DATASET_VERSION = 1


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

    # ------------------------------------------------------ feasibility
    def set_feasibility(self, results, cfg_mapping: dict[str, Any]) -> None:
        """Keep the feasibility gate's verdict per segment (``GateResult`` of :mod:`quadgen.data.feasibility`)
        and the gate's settings, saved with the dataset (``index.json``'s report)."""
        self.report["feasibility"] = {
            "config": cfg_mapping,
            "clips": {r.clip: {"passed": r.passed, "failed": list(r.failed)} for r in results},
        }

    def feasibility_config(self) -> FeasibilityConfig | None:
        """The gate's settings data prep used, or None for a dataset never gated."""
        entry = self.report.get("feasibility")
        if not entry:
            return None
        return FeasibilityConfig.from_mapping(entry["config"], "dataset feasibility")

    def feasible(self, clip_name: str) -> bool:
        """Whether the gate passed the segment ``clip_name`` (True for a dataset never gated)."""
        verdicts = self.report.get("feasibility", {}).get("clips", {})
        return bool(verdicts.get(clip_name, {"passed": True})["passed"])

    def expert_segments(self, gait: str) -> list[Segment]:
        """The segments of ``gait`` that an AMP policy imitates: its training and validation segments (the
        validation split exists to tune the generator; a policy is scored on command tracking, not on clips,
        so keeping it from the expert only thins the data), plus its real test segments when the gait is in
        ``config.expert_real_test_gaits``, less those the gate failed."""
        test = self.config.expert_real_test_gaits
        chosen = [s for s in self.segments_for(gait)
                  if s.split in (TRAIN, VAL) or (s.split == TEST and gait in test and s.synthetic_frames == 0)]
        return [s for s in chosen if self.feasible(s.clip.name)]

    def expert_clips(self, gait: str) -> list[MotionClip]:
        return [s.clip for s in self.expert_segments(gait)]

    def expert_left_out(self, gait: str) -> list[str]:
        """Names of the segments of ``gait`` the gate failed (whatever their split)."""
        return [s.clip.name for s in self.segments_for(gait) if not self.feasible(s.clip.name)]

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

