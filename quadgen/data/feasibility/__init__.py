"""The feasibility gate for expert clips (issue 21): can a robot follow this clip as a gait?

* :mod:`.config` the thresholds per gait (``FeasibilityConfig``, the profiles' ``data.feasibility``);
* :mod:`.com` the whole-body centre of mass from the URDF inertials;
* :mod:`.support` the signed distance of a point to the support polygon of the feet down;
* :mod:`.measures` every per-frame measurement of a clip;
* :mod:`.gate` per-clip figures, checks and verdicts, for one clip or a whole dataset;
* :mod:`.report` the CSV / Markdown report and the MLflow metrics.

The names below are imported on first use, so that the profile schema can read :mod:`.config`
(torch-free) without loading torch.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names for type checkers and linters; at run time __getattr__ imports them
    from quadgen.data.feasibility.com import center_of_mass
    from quadgen.data.feasibility.config import CommandRange, FeasibilityConfig, GaitChecks
    from quadgen.data.feasibility.gate import (CHECKS, GateResult, clip_figures, gate_clip, gate_clips,
                                               gate_dataset)
    from quadgen.data.feasibility.measures import FrameMeasures, measure_clip
    from quadgen.data.feasibility.report import gate_metrics, write_gate_report
    from quadgen.data.feasibility.support import support_margin

_WHERE = {
    "center_of_mass": "com",
    "CommandRange": "config", "FeasibilityConfig": "config", "GaitChecks": "config",
    "CHECKS": "gate", "GateResult": "gate", "clip_figures": "gate", "gate_clip": "gate", "gate_clips": "gate",
    "gate_dataset": "gate",
    "FrameMeasures": "measures", "measure_clip": "measures",
    "gate_metrics": "report", "write_gate_report": "report",
    "support_margin": "support",
}

__all__ = [
    "CHECKS", "CommandRange", "FeasibilityConfig", "FrameMeasures", "GaitChecks", "GateResult",
    "center_of_mass", "clip_figures", "gate_clip", "gate_clips", "gate_dataset", "gate_metrics", "measure_clip",
    "support_margin", "write_gate_report",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
