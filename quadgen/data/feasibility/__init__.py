"""The feasibility gate for expert clips (issue 21): can a robot follow this clip as a gait?

* :mod:`.config` the thresholds per gait (``FeasibilityConfig``, meant for ``configs/``);
* :mod:`.com` the whole-body centre of mass from the URDF inertials;
* :mod:`.support` the signed distance of a point to the support polygon of the feet down;
* :mod:`.measures` every per-frame measurement of a clip;
* :mod:`.gate` per-clip figures, checks and verdicts, for one clip or a whole dataset;
* :mod:`.report` the CSV / Markdown report and the MLflow metrics.
"""

from quadgen.data.feasibility.com import center_of_mass
from quadgen.data.feasibility.config import CommandRange, FeasibilityConfig, GaitChecks
from quadgen.data.feasibility.gate import CHECKS, GateResult, clip_figures, gate_clip, gate_dataset
from quadgen.data.feasibility.measures import FrameMeasures, measure_clip
from quadgen.data.feasibility.report import gate_metrics, write_gate_report
from quadgen.data.feasibility.support import support_margin

__all__ = [
    "CHECKS", "CommandRange", "FeasibilityConfig", "FrameMeasures", "GaitChecks", "GateResult",
    "center_of_mass", "clip_figures", "gate_clip", "gate_dataset", "gate_metrics", "measure_clip",
    "support_margin", "write_gate_report",
]
