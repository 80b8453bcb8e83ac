"""The context of one method's training run: its data, robot constants and directories.

:class:`TrainingContext` is shared by the chain of trainings of a run (PAE -> phases -> CMoE ->
sampler, ...); :class:`MethodConfig` is what it reads of a method's config.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Protocol

from torch import nn

from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.training.documents import load_model
from quadgen.training.runtime import torch_device
from quadgen.training.sequences import SegmentFrames, SequenceConfig
from quadgen.training.trainer import TrainerConfig

MetricsFn = Callable[[int, dict[str, float]], None]
#: ``phases_fn(dataset, cfg, out_dir, frames=...)``: a method's phase computation (writes ``out_dir/phases.pt``).
PhasesFn = Callable[..., Path]


class MethodConfig(Protocol):
    """What this module reads of a method's config (:class:`~quadgen.training.generator.GeneratorConfig`,
    :class:`~quadgen.baselines.rsmt.RSMTConfig`): the networks' model and trainer configs and the shared fields."""

    pae: Any
    cmoe: Any
    sampler: Any
    pae_train: TrainerConfig
    cmoe_train: TrainerConfig
    sampler_train: TrainerConfig
    sequences: SequenceConfig
    cmoe_loss_weights: dict[str, float]
    sampler_loss_weights: dict[str, float]
    foot_height_threshold: float
    device: str
    threads: int | None
    progress: bool

    def resolved(self, fps: float, gaits: tuple[str, ...] | list[str]) -> MethodConfig: ...


class TrainingContext:
    """Data, robot constants and directories shared by the four trainings of one run."""

    def __init__(self, dataset, cfg: MethodConfig, out_dir: str | Path, frames: SegmentFrames | None = None):
        self.dataset = dataset
        self.cfg = cfg.resolved(dataset.fps, dataset.gaits)
        self.out_dir = Path(out_dir)
        self.device = torch_device(self.cfg.device)
        self.robot = dataset.robot
        spec = get_robot(dataset.robot)
        self.kin = get_kinematics(dataset.robot)
        self.lower = spec.lower.float().to(self.device)
        self.upper = spec.upper.float().to(self.device)
        self.foot_radius = float(spec.foot_radius)
        self.dt = 1.0 / float(dataset.fps)
        self._frames = frames
        self._hash: str | None = None

    @property
    def frames(self) -> SegmentFrames:
        if self._frames is None:
            self._frames = SegmentFrames(self.dataset, "train", self.cfg.sequences.include_synthetic)
        return self._frames

    @property
    def data_hash(self) -> str:
        if self._hash is None:
            self._hash = self.dataset.content_hash()
        return self._hash

    def model_path(self, name: str) -> Path:
        return self.out_dir / name / "model.pt"

    def require(self, name: str) -> Path:
        p = self.model_path(name)
        if not p.exists():
            raise FileNotFoundError(f"{p}: the {name} network is not trained yet (run train_{name} first)")
        return p

    def load(self, name: str) -> nn.Module:
        return load_model(self.require(name)).to(self.device)


def prefixed_metrics(on_metrics: MetricsFn | None, name: str) -> MetricsFn | None:
    if on_metrics is None:
        return None
    return lambda step, rec: on_metrics(step, {f"{name}/{k}": v for k, v in rec.items()})
