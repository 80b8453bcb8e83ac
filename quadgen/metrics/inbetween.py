"""In-between benchmark on the held-out test split, per gait and transition length.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Table I (L2 norm of global positions on the test set, last
frame and whole clip, per gait); protocol of RSMT (Song et al. 2023) /
Harvey et al. 2020: transitions of 10, 20 and 40 frames after 10 context
frames, no noise.

Any model can be evaluated: it is a callable
``model(context_states (B, C, 21), target_state (B, 21), n_frames, gait) ->
states (B, n_frames, 21)`` returning the generated frames 1..n_frames after
the last context frame (frame n_frames is at the target's time). The
trained generator gives one with :meth:`quadgen.generate.Generator.as_model`;
an RSMT baseline only needs to be wrapped the same way. With
``context_frames = 1`` the model gets the start frame alone (the
generator then predicts the first phase with its phase predictor).

Metrics, all in metres (or m/s), each averaged over sequences:

* ``l2_pos_last`` / ``l2_pos_mean``: mean over all links of the Euclidean
  distance between generated and ground-truth world link positions (FK of
  the states), at the last generated frame / averaged over the generated
  frames. Unlike RSMT's L2P these are not normalised: a motion displaced by
  d everywhere scores exactly d.
* ``root_err_last`` / ``root_err_mean``: Euclidean root position error.
* ``foot_skating``: mean horizontal speed (m/s) of the feet while in
  contact by height (contact point below ``foot_height_threshold`` at both
  ends of the step), over the generated frames (the step from the start
  frame included); ``foot_skating_gt`` is the same on the ground truth.
* ``joint_limit_violation_rate``: fraction of generated frames with a joint
  outside the robot's limits.
* ``start_target_distance``: mean root distance start -> target (scale of the task).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import torch
from torch import Tensor

from quadgen.models import state as st

Model = Callable[[Tensor, Tensor, int, str], Tensor]

METRICS = ("l2_pos_last", "l2_pos_mean", "root_err_last", "root_err_mean", "foot_skating", "foot_skating_gt",
           "joint_limit_violation_rate", "start_target_distance")


@dataclass
class InbetweenBenchmarkConfig:
    lengths: tuple[int, ...] = (10, 20, 40)
    context_frames: int = 10
    split: str = "test"
    gaits: tuple[str, ...] | None = None  # None: every gait of the dataset
    stride: int = 5  # frames between the starts of consecutive test windows
    max_sequences: int = 512  # per (gait, length); evenly spaced subset beyond that
    foot_height_threshold: float = 0.03
    joint_limit_tolerance: float = 1e-6
    batch_size: int = 512
    include_synthetic: bool = True


# ----------------------------------------------------------------------------- test sequences
def split_windows(dataset, gait: str, length: int, split: str = "test", stride: int = 1,
                 include_synthetic: bool = True) -> Tensor:
    """State windows (N, length, 21) float64 of one gait and split (inside segments)."""
    out = []
    for seg in dataset.segments_for(gait, split):
        c = seg.clip
        if c.num_frames < length or (not include_synthetic and bool(c.synthetic.any())):
            continue
        s = st.pack_state(c.root_pos, c.root_quat, c.joint_pos)
        out.append(s.unfold(0, length, stride).transpose(1, 2))
    if not out:
        return torch.zeros(0, length, st.STATE_DIM, dtype=torch.float64)
    return torch.cat(out, 0)


def _subsample(x: Tensor, k: int) -> Tensor:
    if x.shape[0] <= k:
        return x
    idx = torch.linspace(0, x.shape[0] - 1, k).round().long()
    return x[idx]


# ----------------------------------------------------------------------------- metric functions
def link_distances(pred: Tensor, gt: Tensor, kinematics) -> Tensor:
    """Mean over links of the world link-position distance, per frame: (..., T)."""
    p, _ = st.state_positions(pred, kinematics)
    g, _ = st.state_positions(gt, kinematics)
    return (p - g).norm(dim=-1).mean(-1)


def root_distances(pred: Tensor, gt: Tensor) -> Tensor:
    return (pred[..., st.ROOT_POS] - gt[..., st.ROOT_POS]).norm(dim=-1)


def foot_skating_stats(states: Tensor, kinematics, foot_radius: float, threshold: float, dt: float) -> tuple[float, int]:
    """(sum of horizontal contact-foot speeds, number of contact (step, foot) pairs) of sequences (..., T, 21)."""
    _, feet = st.state_positions(states, kinematics)
    h = feet[..., 2] - foot_radius
    speed = ((feet[..., 1:, :, :2] - feet[..., :-1, :, :2]) / dt).norm(dim=-1)
    low = (h[..., 1:, :] < threshold) & (h[..., :-1, :] < threshold)
    return float((speed * low).sum()), int(low.sum())


def joint_limit_frames(states: Tensor, lower: Tensor, upper: Tensor, tolerance: float = 1e-6) -> Tensor:
    """Bool (..., T): frame has a joint outside [lower - tol, upper + tol]."""
    q = states[..., st.JOINTS]
    lower = lower.to(q.dtype)
    upper = upper.to(q.dtype)
    return ((q < lower - tolerance) | (q > upper + tolerance)).any(-1)


def sequence_metrics(pred: Tensor, gt: Tensor, start: Tensor, robot: str, foot_height_threshold: float = 0.03,
                     dt: float = 1.0 / 30.0, joint_limit_tolerance: float = 1e-6) -> dict[str, float]:
    """Metrics of generated frames ``pred`` (B, n, 21) against ``gt`` (B, n, 21); ``start`` (B, 21) is frame 0."""
    from quadgen.robots import get_kinematics, get_robot

    if pred.shape != gt.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and gt {tuple(gt.shape)} differ")
    spec, kin = get_robot(robot), get_kinematics(robot)
    pred, gt, start = pred.double(), gt.double(), start.double()
    d = link_distances(pred, gt, kin)
    r = root_distances(pred, gt)
    fs, fn = foot_skating_stats(torch.cat([start.unsqueeze(1), pred], 1), kin, spec.foot_radius, foot_height_threshold, dt)
    gs, gn = foot_skating_stats(torch.cat([start.unsqueeze(1), gt], 1), kin, spec.foot_radius, foot_height_threshold, dt)
    jl = joint_limit_frames(pred, spec.lower, spec.upper, joint_limit_tolerance)
    return {
        "l2_pos_last": float(d[:, -1].mean()),
        "l2_pos_mean": float(d.mean()),
        "root_err_last": float(r[:, -1].mean()),
        "root_err_mean": float(r.mean()),
        "foot_skating": fs / fn if fn else float("nan"),
        "foot_skating_gt": gs / gn if gn else float("nan"),
        "joint_limit_violation_rate": float(jl.double().mean()),
        "start_target_distance": float(root_distances(start, gt[:, -1]).mean()),
        "_foot_sum": fs, "_foot_n": fn, "_foot_gt_sum": gs, "_foot_gt_n": gn,
    }


# ----------------------------------------------------------------------------- benchmark
def evaluate_inbetween(model: Model, dataset, cfg: InbetweenBenchmarkConfig | None = None,
                       robot: str | None = None) -> list[dict[str, Any]]:
    """Rows ``{gait, length, context_frames, sequences, <METRICS>}``, one per gait and length.

    Test windows of ``context + length`` frames every ``stride`` frames are
    cut from the ``split`` segments of each gait; the model gets the first
    ``context`` frames and the last frame as target. A gait with no window
    of that length gets ``sequences = 0`` and NaN metrics.
    """
    cfg = cfg or InbetweenBenchmarkConfig()
    robot = robot or dataset.robot
    dt = 1.0 / float(dataset.fps)
    C = int(cfg.context_frames)
    rows = []
    for gait in (cfg.gaits or dataset.gaits):
        for n in cfg.lengths:
            w = _subsample(split_windows(dataset, gait, C + n, cfg.split, cfg.stride, cfg.include_synthetic),
                           cfg.max_sequences)
            row: dict[str, Any] = {"gait": gait, "length": int(n), "context_frames": C, "sequences": int(w.shape[0])}
            if w.shape[0] == 0:
                row.update({m: float("nan") for m in METRICS})
                rows.append(row)
                continue
            acc: dict[str, float] = {}
            total = 0
            for i in range(0, w.shape[0], cfg.batch_size):
                part = w[i:i + cfg.batch_size]
                with torch.inference_mode():
                    pred = model(part[:, :C].float(), part[:, -1].float(), int(n), gait)
                pred = torch.as_tensor(pred).detach().to("cpu", torch.float64)
                if pred.shape != (part.shape[0], n, st.STATE_DIM):
                    raise ValueError(f"model returned {tuple(pred.shape)}, expected {(part.shape[0], n, st.STATE_DIM)}")
                m = sequence_metrics(pred, part[:, C:], part[:, C - 1], robot, cfg.foot_height_threshold, dt,
                                     cfg.joint_limit_tolerance)
                b = part.shape[0]
                for k, v in m.items():
                    if k.startswith("_"):
                        acc[k] = acc.get(k, 0.0) + v
                    elif not k.startswith("foot_skating"):
                        acc[k] = acc.get(k, 0.0) + v * b
                total += b
            for k in METRICS:
                if k == "foot_skating":
                    row[k] = acc["_foot_sum"] / acc["_foot_n"] if acc["_foot_n"] else float("nan")
                elif k == "foot_skating_gt":
                    row[k] = acc["_foot_gt_sum"] / acc["_foot_gt_n"] if acc["_foot_gt_n"] else float("nan")
                else:
                    row[k] = acc[k] / total
            rows.append(row)
    return rows


# ----------------------------------------------------------------------------- tables
def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.4f}"
    return str(v)


def markdown_table(rows: list[dict[str, Any]], columns: Sequence[str] | None = None) -> str:
    columns = list(columns or rows[0].keys())
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def table_one(rows: list[dict[str, Any]], model_name: str = "ours") -> str:
    """Table-I layout per length: rows 'last frame' / 'whole clip' (l2_pos), columns the gaits."""
    out = []
    gaits = list(dict.fromkeys(r["gait"] for r in rows))
    for n in sorted({r["length"] for r in rows}):
        by = {r["gait"]: r for r in rows if r["length"] == n}
        t = [{"": f"last frame, {model_name}", **{g: by[g]["l2_pos_last"] if g in by else float("nan") for g in gaits}},
             {"": f"whole clip, {model_name}", **{g: by[g]["l2_pos_mean"] if g in by else float("nan") for g in gaits}}]
        out.append(f"**{n} frames** (L2 of global link positions, m)\n\n" + markdown_table(t, ["", *gaits]))
    return "\n\n".join(out)


def write_tables(rows: list[dict[str, Any]], out_dir: str | Path, name: str = "inbetween",
                 model_name: str = "ours") -> tuple[Path, Path]:
    """Write ``<name>.csv`` and ``<name>.md`` atomically; returns both paths."""
    from quadgen.utils.io import atomic_write_text

    if not rows:
        raise ValueError("write_tables: no rows")
    out_dir = Path(out_dir)
    cols = list(rows[0].keys())
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()})
    csv_path = atomic_write_text(out_dir / f"{name}.csv", buf.getvalue())
    md = (f"# In-between benchmark ({model_name})\n\nMetres (foot skating in m/s); '–': no test window that long.\n\n"
          + markdown_table(rows, cols) + "\n\n" + table_one(rows, model_name) + "\n")
    md_path = atomic_write_text(out_dir / f"{name}.md", md)
    return csv_path, md_path
