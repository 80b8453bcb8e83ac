"""The trained networks of an in-between method, frozen for inference."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, ClassVar, Self

import torch
from torch import nn

from quadgen.models.fused_rollout import FusedRollout
from quadgen.training.documents import read_model_doc


@dataclasses.dataclass
class TrainedInbetweenModel:
    """What every trained in-between method holds at inference: its networks and what they were trained on.

    The PAE, CMoE and sampler of :mod:`quadgen.models` (the paper's generator adds its phase
    predictor, :class:`quadgen.training.trained_generator.Generator`; RSMT, Song et al. 2023, has none,
    :class:`quadgen.baselines.rsmt.RSMTModel`), frozen in eval mode; the robot, frame rate and
    gaits of the data; the run document (``info``) and its directory (``path``). A subclass
    names its networks in :attr:`NETWORKS` (the order of its run document) and writes its own
    phases and ``generate``; the rollout of the sampler through the frozen CMoE is shared
    (:meth:`fused_rollout`).
    """

    #: the networks a subclass adds after ``pae, cmoe, sampler`` are fields of its own, and named here
    NETWORKS: ClassVar[tuple[str, ...]] = ("pae", "cmoe", "sampler")

    pae: nn.Module
    cmoe: nn.Module
    sampler: nn.Module
    robot: str = dataclasses.field(kw_only=True)
    fps: float = dataclasses.field(kw_only=True)
    gaits: tuple[str, ...] = dataclasses.field(kw_only=True)
    path: Path | None = dataclasses.field(default=None, kw_only=True)
    info: dict[str, Any] = dataclasses.field(default_factory=dict, kw_only=True)
    device: torch.device = dataclasses.field(default_factory=lambda: torch.device("cpu"), kw_only=True)
    #: use :class:`quadgen.models.fused_rollout.FusedRollout` (same maths, fewer and larger ops); False: the
    #: modules step by step.
    fast: bool = dataclasses.field(default=True, kw_only=True)

    def __post_init__(self) -> None:
        for m in self.modules():
            m.eval()
            m.requires_grad_(False)
        self._fused: FusedRollout | None = None

    @classmethod
    def load(cls, path_or_dir: str | Path, device: str | torch.device, filename: str, fmt: str,
             train_hint: str) -> Self:
        """The model of the run document ``filename`` (:func:`read_model_doc`), on ``device``."""
        doc, root, nets = read_model_doc(path_or_dir, filename, fmt, cls.NETWORKS, train_hint)
        model = cls(**nets, robot=doc["robot"], fps=float(doc["fps"]), gaits=tuple(doc["gaits"]), path=root, info=doc)
        return model.to(device)

    def modules(self) -> list[nn.Module]:
        return [getattr(self, name) for name in self.NETWORKS]

    def to(self, device: str | torch.device) -> Self:
        self.device = torch.device(device)
        for m in self.modules():
            m.to(self.device)
        self._fused = None
        return self

    @property
    def phase_channels(self) -> int:
        return int(self.pae.cfg.phase_channels)

    @property
    def context_frames(self) -> int:
        """Context frames the sampler was trained with (its run document's ``context_frames``)."""
        return int(self.info.get("context_frames", 10))

    def fused_rollout(self) -> FusedRollout:
        """The sampler and CMoE as one :class:`FusedRollout`, built once per device."""
        if self._fused is None:
            self._fused = FusedRollout(self.sampler, self.cmoe)
        return self._fused
