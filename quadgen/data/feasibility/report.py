"""The gate's report: one row per clip (CSV and Markdown, written atomically) and flat MLflow metrics.

:func:`write_gate_report` writes ``<stem>.csv`` (every figure at full precision) and
``<stem>.md`` (a summary per gait, then every clip with its figures and failed checks) into a
folder, e.g. next to the dataset; :func:`gate_metrics` gives the numbers to log to MLflow
(``feasibility.<gait>.clips``, ``.passed``, ``.passed_frames_share`` and, per check, the clips
that failed it). Both are built before anything is written, so a bad row writes nothing.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any, Sequence

from quadgen.data.feasibility.gate import CHECKS, GateResult
from quadgen.utils.io import atomic_write_text
from quadgen.utils.markdown import pipe_table

#: the Markdown table's figure columns (the CSV has them all)
MARKDOWN_FIGURES = (
    "feet_down_0_share", "feet_down_1_share", "feet_down_2_share", "feet_down_3_share", "feet_down_4_share",
    "lifted_contact_share", "com_inside_share", "trunk_inside_share", "com_margin_median_m",
    "forward_speed_median_mps", "yaw_rate_abs_median", "yaw_outside_share", "skating_worst_foot_mps",
    "penetration_max_m", "joint_limit_share",
)


def _gaits(results: Sequence[GateResult]) -> list[str]:
    return list(dict.fromkeys(r.gait for r in results))


def gate_metrics(results: Sequence[GateResult]) -> dict[str, float]:
    """Flat metrics per gait: clips, clips passed, the share of frames in clips that passed, failures per check."""
    out: dict[str, float] = {}
    for gait in _gaits(results):
        rows = [r for r in results if r.gait == gait]
        frames = sum(r.frames for r in rows)
        out[f"feasibility.{gait}.clips"] = float(len(rows))
        out[f"feasibility.{gait}.passed"] = float(sum(r.passed for r in rows))
        out[f"feasibility.{gait}.passed_frames_share"] = sum(r.frames for r in rows if r.passed) / frames
        for c in CHECKS:
            out[f"feasibility.{gait}.failed.{c.name}"] = float(sum(c.name in r.failed for r in rows))
    return out


def _cell(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "n/a" if not math.isfinite(v) else f"{v:.3g}"
    return str(v).replace("|", "\\|")


def summary_rows(results: Sequence[GateResult]) -> list[dict[str, Any]]:
    """Per gait (real and synthetic apart): clips, clips passed, frames, frames in clips that passed."""
    rows = []
    for gait in _gaits(results):
        for synthetic in (False, True):
            part = [r for r in results if r.gait == gait and r.synthetic == synthetic]
            if part:
                rows.append({"gait": gait, "kind": "synthetic" if synthetic else "real", "clips": len(part),
                             "passed": sum(r.passed for r in part), "frames": sum(r.frames for r in part),
                             "passed_frames": sum(r.frames for r in part if r.passed)})
    return rows


def gate_csv(results: Sequence[GateResult]) -> str:
    rows = [r.row() for r in results]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(dict.fromkeys(k for row in rows for k in row)), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def gate_markdown(results: Sequence[GateResult], title: str = "Feasibility gate") -> str:
    summary = summary_rows(results)
    lines = [f"# {title}", "", "## Clips passed, per gait", ""]
    header = list(summary[0]) if summary else ["gait"]
    lines += pipe_table(header, [[_cell(r[k]) for k in header] for r in summary])
    lines += ["", "## Every clip", ""]
    header = ["clip", "gait", "split", "source", "synthetic", "frames", *MARKDOWN_FIGURES, "failed"]
    lines += pipe_table(header, [[_cell(r.row()[k]) for k in header] for r in results])
    return "\n".join(lines) + "\n"


def write_gate_report(results: Sequence[GateResult], folder: str | Path, stem: str = "feasibility_gate",
                      title: str = "Feasibility gate") -> tuple[Path, Path]:
    """Write ``<stem>.csv`` and ``<stem>.md`` into ``folder``, each atomically; returns both paths."""
    folder = Path(folder)
    text_csv, text_md = gate_csv(results), gate_markdown(results, title)
    folder.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(folder / f"{stem}.csv", text_csv), atomic_write_text(folder / f"{stem}.md", text_md)
