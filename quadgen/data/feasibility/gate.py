"""The feasibility gate: per clip, its figures (:func:`clip_figures`) and the checks it fails (:func:`gate_clip`).

A clip's figures summarise the per-frame measurements of :mod:`.measures` (shares are of frames,
or of expert pairs for the yaw rate); the checks compare them with the gait's
:class:`~quadgen.data.feasibility.config.GaitChecks`. A check whose threshold is ``None``, or
whose figure is undefined for the clip (a command axis not given, no foot ever in contact for the
skating), is not run. :func:`gate_dataset` gates every segment of a
:class:`~quadgen.data.dataset.GaitDataset`, the synthetic tripods and the mirrored real tripod included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, NamedTuple

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.feasibility.config import CommandRange, FeasibilityConfig, GaitChecks
from quadgen.data.feasibility.measures import FrameMeasures, measure_clip
from quadgen.data.gait import source_group
from quadgen.vocabulary import FOOT_NAMES


def _share(mask: Tensor) -> float:
    return float(mask.to(torch.float64).mean()) if mask.numel() else math.nan


def _median(x: Tensor) -> float:
    x = x[torch.isfinite(x)]
    return float(x.median()) if x.numel() else math.nan


def _max_finite(x: Tensor) -> float:
    x = x[torch.isfinite(x)]
    return float(x.max()) if x.numel() else math.nan


def _outside(x: Tensor, bounds: tuple[float, float] | None) -> float:
    return math.nan if bounds is None else _share((x < bounds[0]) | (x > bounds[1]))


def clip_figures(m: FrameMeasures, lifted_foot: str, command: CommandRange) -> dict[str, float]:
    """The clip's figures, in report order (shares in [0, 1], m, m/s, rad/s).

    ``skating_worst_foot_mps`` is the worst foot's mean stance slip: one sliding foot is not averaged
    away by three that stand still."""
    figures = {f"feet_down_{n}_share": _share(m.feet_down == n) for n in range(5)}
    supported = m.feet_down >= 3
    stance_steps = m.skating_mask.sum(0)  # (4,)
    slip = (m.skating * m.skating_mask).sum(0) / stance_steps.clamp_min(1)
    slip = torch.where(stance_steps > 0, slip, torch.full_like(slip, math.nan))
    figures.update({
        "support3_share": _share(supported),
        "lifted_contact_share": _share(m.contact[:, FOOT_NAMES.index(lifted_foot)]),
        "com_inside_share": _share(supported & (m.com_margin > 0)),
        "trunk_inside_share": _share(supported & (m.trunk_margin > 0)),
        "com_margin_median_m": _median(m.com_margin),
        "com_trunk_offset_median_m": _median((m.com - m.trunk).norm(dim=-1)),
        "forward_speed_median_mps": _median(m.forward_speed),
        "speed_outside_share": _outside(m.forward_speed, command.lin_vel_x),
        "yaw_rate_abs_median": _median(m.yaw_rate.abs()),
        "yaw_outside_share": _outside(m.yaw_rate, command.yaw_rate),
        "skating_worst_foot_mps": _max_finite(slip),
        "penetration_max_m": float(m.penetration.max()),
        "joint_limit_share": _share((m.joint_excess > 0).any(-1)),
        "joint_excess_max_rad": float(m.joint_excess.max()),
    })
    return figures


class Check(NamedTuple):
    name: str
    figure: str
    threshold: str  # the GaitChecks field
    at_most: bool


#: every check, in report order: (name, the figure it reads, its GaitChecks threshold, figure <= threshold?)
CHECKS = (
    Check("support3", "support3_share", "min_support3_share", False),
    Check("lifted_foot", "lifted_contact_share", "max_lifted_contact_share", True),
    Check("com_support", "com_inside_share", "min_com_inside_share", False),
    Check("speed", "forward_speed_median_mps", "min_median_forward_speed", False),
    Check("speed_range", "speed_outside_share", "max_speed_outside_share", True),
    Check("yaw_range", "yaw_outside_share", "max_yaw_outside_share", True),
    Check("skating", "skating_worst_foot_mps", "max_skating_mps", True),
    Check("penetration", "penetration_max_m", "max_penetration_m", True),
    Check("joint_limits", "joint_limit_share", "max_joint_limit_share", True),
)


def failed_checks(figures: dict[str, float], checks: GaitChecks) -> tuple[list[str], list[str]]:
    """(the checks run, those failed) for a clip's figures."""
    run, failed = [], []
    for c in CHECKS:
        threshold, value = getattr(checks, c.threshold), figures[c.figure]
        if threshold is None or not math.isfinite(value):
            continue
        run.append(c.name)
        if (value > threshold) if c.at_most else (value < threshold):
            failed.append(c.name)
    return run, failed


@dataclass
class GateResult:
    """One clip through the gate: who it is, its figures and the checks it failed."""

    clip: str
    gait: str
    frames: int
    source: str
    synthetic: bool
    split: str = ""
    checked: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    figures: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return not self.failed

    def row(self) -> dict[str, Any]:
        """A flat row for the report (``failed`` as ``;``-joined names)."""
        return {"clip": self.clip, "gait": self.gait, "split": self.split, "source": self.source,
                "synthetic": self.synthetic, "frames": self.frames, "passed": self.passed,
                "failed": ";".join(self.failed), **self.figures}


def gate_clip(clip: MotionClip, gait: str, cfg: FeasibilityConfig | None = None, split: str = "") -> GateResult:
    """Measure ``clip`` as an expert clip of ``gait`` and check it against the gait's thresholds."""
    cfg = cfg or FeasibilityConfig()
    if gait not in cfg.checks:
        raise ValueError(f"{clip.source or clip.name}: gait {gait!r} has no feasibility checks (known: {sorted(cfg.checks)})")
    m = measure_clip(clip, cfg.smooth_s, cfg.joint_limit_tolerance)
    figures = clip_figures(m, cfg.lifted_foot, cfg.command(gait))
    checked, failed = failed_checks(figures, cfg.checks[gait])
    return GateResult(clip=clip.name, gait=gait, frames=clip.num_frames, source=source_group(clip),
                      synthetic=bool(clip.synthetic.any()), split=split, checked=checked, failed=failed,
                      figures=figures)


def gate_dataset(dataset, cfg: FeasibilityConfig | None = None,
                 progress: Callable[[str], None] | None = None) -> list[GateResult]:
    """Every segment of a :class:`~quadgen.data.dataset.GaitDataset` through the gate, in the dataset's order."""
    cfg = cfg or FeasibilityConfig()
    results = []
    for i, seg in enumerate(dataset.segments, 1):
        results.append(gate_clip(seg.clip, seg.gait, cfg, seg.split))
        if progress is not None:
            progress(f"feasibility [{i}/{len(dataset.segments)}] {seg.clip.name}: "
                     + ("pass" if results[-1].passed else "fail: " + ", ".join(results[-1].failed)))
    return results


def gate_clips(clips, gait: str, cfg: FeasibilityConfig | None = None,
               split: str = "") -> tuple[list[MotionClip], list[GateResult]]:
    """Clips of one gait (generated, time-scaled: made outside the dataset) through the gate: (those that pass, every result)."""
    cfg = cfg or FeasibilityConfig()
    results = [gate_clip(c, gait, cfg, split) for c in clips]
    return [c for c, r in zip(clips, results) if r.passed], results
