"""The phases of a run's frames: computed once by a method's PAE, cached in ``phases.pt``, loaded back."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import torch
from torch import nn

from quadgen.training.context import PhasesFn, TrainingContext
from quadgen.training.documents import load_model
from quadgen.training.sequences import SegmentFrames
from quadgen.utils.io import atomic_path, file_sha256


def compute_phases_cached(ctx: TrainingContext, header: dict[str, Any], attach: Callable[[SegmentFrames, nn.Module, TrainingContext], Any]
                    ) -> Path:
    """The cached phase computation of a method (``phases.pt`` next to ``pae/``); ``attach(frames, pae, ctx)`` sets the phases of
    one split's frames, ``header`` goes into ``phases.pt`` after the hashes."""
    dataset = ctx.dataset
    pae_path = ctx.require("pae")
    pae_sha = file_sha256(pae_path)
    path = ctx.out_dir / "phases.pt"
    if path.exists():
        old = torch.load(path, map_location="cpu", weights_only=True)
        if old.get("pae_sha256") == pae_sha and old.get("dataset_hash") == ctx.data_hash:
            return path
    pae = load_model(pae_path).to(ctx.device)
    out: dict[str, Any] = {"pae_sha256": pae_sha, "dataset_hash": ctx.data_hash, **header, "splits": {}}
    for split in ("train", "test"):
        try:
            f = ctx.frames if split == "train" else SegmentFrames(dataset, split, ctx.cfg.sequences.include_synthetic)
        except ValueError:
            continue
        attach(f, pae, ctx)
        out["splits"][split] = {"phase": f.phase, "amplitude": f.amplitude, "frequency": f.frequency,
                                "segment_ids": list(f.segment_ids)}
    with atomic_path(path) as tmp:
        torch.save(out, tmp)
    return path


def load_phases(frames: SegmentFrames, out_dir: str | Path) -> SegmentFrames:
    """Attach the phases stored by :func:`compute_phases_cached` to ``frames`` (same split and segments)."""
    path = Path(out_dir) / "phases.pt"
    if not path.exists():
        raise FileNotFoundError(f"{path}: phases not computed yet (run compute_phases first)")
    data = torch.load(path, map_location="cpu", weights_only=True)
    sp = data["splits"].get(frames.split)
    if sp is None or list(sp["segment_ids"]) != list(frames.segment_ids):
        raise ValueError(f"{path}: stored phases do not match the segments of split {frames.split!r}")
    frames.set_phases(sp["phase"], sp["amplitude"], sp["frequency"])
    return frames


def frames_with_phases(ctx: TrainingContext, phases_fn: PhasesFn) -> SegmentFrames:
    """The train frames of ``ctx`` with phases: computed by the method's ``phases_fn`` or loaded."""
    f = ctx.frames
    if f.phase is None:
        phases_fn(ctx.dataset, ctx.cfg, ctx.out_dir, frames=f)
        if f.phase is None:
            load_phases(f, ctx.out_dir)
    return f
