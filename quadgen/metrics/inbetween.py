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
trained generator gives one with :meth:`quadgen.stages.generate.Generator.as_model`;
an RSMT baseline only needs to be wrapped the same way. With
``context_frames = 1`` the model gets the start frame alone (the
generator then predicts the first phase with its phase predictor).

Metrics, per gait and length, each with its number of test windows
(``sequences``) and, for the main ones, a 95 % bootstrap confidence interval
over windows (``<metric>_ci_lo`` / ``_ci_hi``):

* ``l2_pos_last`` / ``l2_pos_mean`` (m): mean over all links of the Euclidean
  distance between generated and ground-truth world link positions (FK of
  the states), at the last generated frame / averaged over the generated
  frames. Unlike RSMT's L2P these are not normalised: a motion displaced by
  d everywhere scores exactly d.
* ``root_err_last`` / ``root_err_mean`` (m): Euclidean root position error.
* ``target_reach``: last-frame root error over the start-target distance,
  pooled (sum of errors / sum of distances); 0 reaches the target, 1 is no
  closer than not moving at all.
* ``foot_skating`` (m/s): mean horizontal toe speed while in contact by
  height (contact point below ``foot_height_threshold`` at both ends of the
  step), pooled over the generated frames (the step from the start frame
  included); ``foot_skating_gt`` is the same on the ground truth.
* ``ground_penetration`` (m): mean depth of the toe spheres below the ground
  plane over generated frames and feet (0 when above); ``_max`` the deepest.
* ``joint_limit_violation_rate``: fraction of generated frames with a joint
  outside the robot's limits, on the raw model output (nothing is clamped
  before this count).
* ``style_accuracy``: fraction of generated frames that the project's gait
  labeller (:mod:`quadgen.data.gait`, contacts of the context plus the
  generated frames) gives the requested gait, counted only where the
  generated feet step (see :func:`style_hits`).
* ``velocity_error`` (m/s): |mean horizontal root speed of the generated
  frames - the speed asked for|, where the speed asked for is the planar
  start-target distance over the transition's duration.
* ``start_target_distance`` (m): mean root distance start -> target (scale).

``evaluate_inbetween(GROUND_TRUTH, ...)`` scores the test windows themselves
(L2 terms 0): the reference for skating, penetration, style and speed.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any, Callable, Sequence

import torch
from torch import Tensor

from quadgen.data.clip import MotionClip
from quadgen.data.gait import GaitConfig, clip_contacts, clip_speed, dataset_gait, label_frames, source_group
from quadgen.metrics.spec import CI_METRICS, MARKDOWN_METRICS, METRIC_NAMES, POOLED
from quadgen.metrics.take_bootstrap import PER_WINDOW
from quadgen.models import state as st
from quadgen.robots.spec import get_kinematics, get_robot
from quadgen.utils.io import atomic_write_text
from quadgen.utils.markdown import pipe_table
from quadgen.metrics.config import (  # noqa: F401 (moved to quadgen.metrics.config; importable from here too)
    InbetweenBenchmarkConfig,
)

Model = Callable[[Tensor, Tensor, int, str], Tensor]

#: the benchmark's metric columns, in order (:mod:`quadgen.metrics.spec` describes each; ``CI_METRICS``, those
#: with a bootstrap interval, comes from there too)
METRICS = METRIC_NAMES

#: pass as the model to score the ground-truth windows themselves
GROUND_TRUTH = None


# ----------------------------------------------------------------------------- test sequences
def split_windows(dataset, gait: str, length: int, split: str = "test", stride: int = 1,
                  include_synthetic: bool = False, synthetic_only: bool = False,
                  with_sources: bool = False, with_takes: bool = False):
    """State windows (N, length, 21) float64 of one gait and split (inside segments).

    ``include_synthetic=False`` drops segments holding augmented frames;
    ``synthetic_only=True`` keeps only those (to report them apart).
    ``with_sources=True`` also returns each window's source group (the data
    folder it came from, which sets how contacts are read off it).
    """
    out, sources, takes = [], [], []
    for seg in dataset.segments_for(gait, split):
        c = seg.clip
        synthetic = c.synthetic is not None and bool(c.synthetic.any())
        if c.num_frames < length or (synthetic_only and not synthetic) or \
                (not synthetic_only and not include_synthetic and synthetic):
            continue
        s = st.pack_state(c.root_pos, c.root_quat, c.joint_pos)
        w = s.unfold(0, length, stride).transpose(1, 2)
        out.append(w)
        sources += [source_group(c)] * w.shape[0]
        takes += [seg.origin] * w.shape[0]
    windows = torch.cat(out, 0) if out else torch.zeros(0, length, st.STATE_DIM, dtype=torch.float64)
    if with_takes:
        return windows, sources, takes
    return (windows, sources) if with_sources else windows


def _subsample(n: int, k: int) -> Tensor:
    """Indices of at most ``k`` of ``n`` items, evenly spaced."""
    if n <= k:
        return torch.arange(n)
    return torch.linspace(0, n - 1, k).round().long()


# ----------------------------------------------------------------------------- metric functions
def link_distances(pred: Tensor, gt: Tensor, kinematics) -> Tensor:
    """Mean over links of the world link-position distance, per frame: (..., T)."""
    p, _ = st.state_positions(pred, kinematics)
    g, _ = st.state_positions(gt, kinematics)
    return (p - g).norm(dim=-1).mean(-1)


def root_distances(pred: Tensor, gt: Tensor) -> Tensor:
    return (pred[..., st.ROOT_POS] - gt[..., st.ROOT_POS]).norm(dim=-1)


def foot_skating_per_sequence(states: Tensor, kinematics, foot_radius: float, threshold: float,
                              dt: float) -> tuple[Tensor, Tensor]:
    """Per sequence (B,): sum of horizontal contact-toe speeds and number of contact (step, foot) pairs."""
    _, feet = st.state_positions(states, kinematics)
    h = feet[..., 2] - foot_radius
    speed = ((feet[..., 1:, :, :2] - feet[..., :-1, :, :2]) / dt).norm(dim=-1)
    low = (h[..., 1:, :] < threshold) & (h[..., :-1, :] < threshold)
    return (speed * low).flatten(1).sum(1), low.flatten(1).sum(1).to(speed.dtype)


def foot_skating_stats(states: Tensor, kinematics, foot_radius: float, threshold: float, dt: float) -> tuple[float, int]:
    """(sum of horizontal contact-foot speeds, number of contact (step, foot) pairs) of sequences (B, T, 21)."""
    total, count = foot_skating_per_sequence(states.reshape(-1, *states.shape[-2:]), kinematics, foot_radius,
                                             threshold, dt)
    return float(total.sum()), int(count.sum())


def penetration_depth(states: Tensor, kinematics, foot_radius: float) -> Tensor:
    """Depth (m) of each toe sphere below the ground plane z = 0, (..., T, 4); 0 above it."""
    _, feet = st.state_positions(states, kinematics)
    return torch.relu(foot_radius - feet[..., 2])


def joint_limit_frames(states: Tensor, lower: Tensor, upper: Tensor, tolerance: float = 1e-6) -> Tensor:
    """Bool (..., T): frame has a joint outside [lower - tol, upper + tol]."""
    q = states[..., st.JOINTS]
    lower = lower.to(q.dtype)
    upper = upper.to(q.dtype)
    return ((q < lower - tolerance) | (q > upper + tolerance)).any(-1)


def planar_speed_error(pred: Tensor, start: Tensor, target: Tensor, dt: float) -> Tensor:
    """Per sequence (B,): |mean horizontal root speed of ``pred`` (B, n, 21) - planar start-target distance / (n dt)|."""
    path = torch.cat([start.unsqueeze(1), pred], 1)[..., :2]
    speed = ((path[:, 1:] - path[:, :-1]) / dt).norm(dim=-1).mean(1)
    asked = (target[:, :2] - start[:, :2]).norm(dim=-1) / (pred.shape[1] * dt)
    return (speed - asked).abs()


def style_hits(context: Tensor, pred: Tensor, gait: str, robot: str, fps: float,
               sources: Sequence[str] | None = None) -> Tensor:
    """Per sequence (B,): fraction of generated frames the gait labeller gives ``gait``, 0 when they do not step.

    Each sequence is labelled as one clip (context + generated frames, so a
    short transition still spans a gait cycle); only the generated frames
    count. The labeller reads gaits off contact patterns, and a pose frozen
    mid-stride has one (a frozen trot keeps its diagonal pair down), so the
    generated frames also have to *step*: at least three feet must be in
    contact for between ``step_min_duty`` and ``step_max_duty`` of them (the
    labeller's own bounds; a tripod's fourth foot stays up). ``sources``: the
    source group of each test window, so every method's frames are read with
    the contact rule of the data they are compared with.
    """
    gcfg = GaitConfig()
    C = context.shape[1]
    seqs = torch.cat([context, pred], 1).to(torch.float64)
    hits = torch.zeros(seqs.shape[0], dtype=torch.float64)
    # The labeller works on one clip (its contact thresholds are per clip), so this loops over sequences.
    for i in range(seqs.shape[0]):
        pos, quat, joints = st.unpack_state(seqs[i])
        meta = {"source_group": sources[i]} if sources is not None else {}
        clip = MotionClip(name="inbetween", robot=robot, fps=fps, root_pos=pos, root_quat=quat, joint_pos=joints,
                          source="quadgen.generate", meta=meta)
        contacts = clip_contacts(clip, gcfg)
        duty = contacts[C:].to(torch.float64).mean(0)
        stepping = int(((duty >= gcfg.step_min_duty) & (duty <= gcfg.step_max_duty)).sum()) >= 3
        if not stepping:
            continue
        labels = label_frames(contacts, fps, clip_speed(clip), gcfg)[C:]
        hits[i] = sum(dataset_gait(lab) == gait for lab in labels) / len(labels)
    return hits


def per_sequence_metrics(pred: Tensor, gt: Tensor, context: Tensor, robot: str, gait: str | None = None,
                         foot_height_threshold: float = 0.03, dt: float = 1.0 / 30.0,
                         joint_limit_tolerance: float = 1e-6, sources: Sequence[str] | None = None) -> dict[str, Tensor]:
    """Per-sequence values (B,) of generated frames ``pred`` (B, n, 21) against ``gt`` (B, n, 21).

    ``context`` (B, C, 21) ends with the start frame. Pooled metrics come as
    numerator / denominator pairs (``_foot_sum`` / ``_foot_n``, ...). Style
    is labelled only when ``gait`` is given.
    """
    if pred.shape != gt.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and gt {tuple(gt.shape)} differ")
    spec, kin = get_robot(robot), get_kinematics(robot)
    pred, gt, context = pred.double(), gt.double(), context.double()
    start = context[:, -1]
    d = link_distances(pred, gt, kin)
    r = root_distances(pred, gt)
    fs, fn = foot_skating_per_sequence(torch.cat([start.unsqueeze(1), pred], 1), kin, spec.foot_radius,
                                       foot_height_threshold, dt)
    gs, gn = foot_skating_per_sequence(torch.cat([start.unsqueeze(1), gt], 1), kin, spec.foot_radius,
                                       foot_height_threshold, dt)
    depth = penetration_depth(pred, kin, spec.foot_radius)
    out = {
        "l2_pos_last": d[:, -1], "l2_pos_mean": d.mean(1), "root_err_last": r[:, -1], "root_err_mean": r.mean(1),
        "joint_limit_violation_rate": joint_limit_frames(pred, spec.lower, spec.upper, joint_limit_tolerance).double().mean(1),
        "ground_penetration": depth.flatten(1).mean(1), "ground_penetration_max": depth.flatten(1).amax(1),
        "velocity_error": planar_speed_error(pred, start, gt[:, -1], dt),
        "start_target_distance": root_distances(start, gt[:, -1]),
        "_foot_sum": fs, "_foot_n": fn, "_foot_gt_sum": gs, "_foot_gt_n": gn,
    }
    if gait is not None:
        out["style_accuracy"] = style_hits(context, pred, gait, robot, 1.0 / dt, sources)
    return out


def sequence_metrics(pred: Tensor, gt: Tensor, start: Tensor, robot: str, foot_height_threshold: float = 0.03,
                     dt: float = 1.0 / 30.0, joint_limit_tolerance: float = 1e-6) -> dict[str, float]:
    """Batch means of :func:`per_sequence_metrics` (start (B, 21) as a one-frame context; no style)."""
    per = per_sequence_metrics(pred, gt, start.unsqueeze(1), robot, None, foot_height_threshold, dt,
                               joint_limit_tolerance)
    return _summarise(per, bootstrap=0)


# ----------------------------------------------------------------------------- aggregation
def _summarise(per: dict[str, Tensor], bootstrap: int, seed: int = 0) -> dict[str, Any]:
    """Means (pooled ratios where :data:`quadgen.metrics.spec.POOLED` says) and bootstrap 95 % intervals
    over sequences."""
    n = int(next(iter(per.values())).shape[0])
    out: dict[str, Any] = {}

    def value(x: dict[str, Tensor], metric: str) -> Tensor:
        if metric in POOLED:
            num, den = POOLED[metric]
            d = x[den].sum(-1)
            return torch.where(d > 0, x[num].sum(-1) / d.clamp_min(1e-300), torch.full_like(d, math.nan))
        return x[metric].mean(-1)

    for k in METRICS:
        if k in per or k in POOLED:
            out[k] = float(value(per, k)) if n else math.nan
        else:
            out[k] = math.nan
    out.update({k: float(v.sum()) for k, v in per.items() if k.startswith("_")})
    if bootstrap and n > 1:
        gen = torch.Generator().manual_seed(int(seed))
        idx = torch.randint(0, n, (int(bootstrap), n), generator=gen)
        resampled = {k: v[idx] for k, v in per.items()}
        for k in CI_METRICS:
            if k not in per and k not in POOLED:
                continue
            vals = value(resampled, k)
            vals = vals[torch.isfinite(vals)]
            lo, hi = (torch.quantile(vals, torch.tensor([0.025, 0.975], dtype=vals.dtype)).tolist()
                      if vals.numel() else (math.nan, math.nan))
            out[f"{k}_ci_lo"], out[f"{k}_ci_hi"] = lo, hi
    return out


def ci_columns() -> list[str]:
    return [f"{k}_ci_{e}" for k in CI_METRICS for e in ("lo", "hi")]


# ----------------------------------------------------------------------------- benchmark
def evaluate_inbetween(model: Model | None, dataset, cfg: InbetweenBenchmarkConfig | None = None,
                       robot: str | None = None, synthetic_only: bool = False) -> list[dict[str, Any]]:
    """Rows ``{gait, length, context_frames, sequences, <METRICS>, <CI columns>}``, one per gait and length.

    Test windows of ``context + length`` frames every ``stride`` frames are
    cut from the ``split`` segments of each gait; the model gets the first
    ``context`` frames and the last frame as target. A gait with no window
    of that length gets ``sequences = 0`` and NaN metrics. ``model=None``
    (:data:`GROUND_TRUTH`) scores the windows themselves.
    ``synthetic_only``: score only the windows of augmented segments (reported
    apart from the test numbers).
    """
    cfg = cfg or InbetweenBenchmarkConfig()
    robot = robot or dataset.robot
    dt = 1.0 / float(dataset.fps)
    C = int(cfg.context_frames)
    rows = []
    for gait in (cfg.gaits or dataset.gaits):
        for n in cfg.lengths:
            w, sources, takes = split_windows(dataset, gait, C + n, cfg.split, cfg.stride, cfg.include_synthetic,
                                              synthetic_only, with_takes=True)
            keep = _subsample(w.shape[0], cfg.max_sequences)
            w, sources, takes = w[keep], [sources[i] for i in keep.tolist()], [takes[i] for i in keep.tolist()]
            row: dict[str, Any] = {"gait": gait, "length": int(n), "context_frames": C, "sequences": int(w.shape[0])}
            if w.shape[0] == 0:
                row.update({m: float("nan") for m in METRICS})
                row.update({c: float("nan") for c in ci_columns()})
                rows.append(row)
                continue
            parts: list[dict[str, Tensor]] = []
            for i in range(0, w.shape[0], cfg.batch_size):
                part = w[i:i + cfg.batch_size]
                if model is None:
                    pred = part[:, C:]
                else:
                    with torch.inference_mode():
                        pred = model(part[:, :C].float(), part[:, -1].float(), int(n), gait)
                    pred = torch.as_tensor(pred).detach().to("cpu", torch.float64)
                if pred.shape != (part.shape[0], n, st.STATE_DIM):
                    raise ValueError(f"model returned {tuple(pred.shape)}, expected {(part.shape[0], n, st.STATE_DIM)}")
                parts.append(per_sequence_metrics(pred, part[:, C:], part[:, :C], robot,
                                                  gait if cfg.style_accuracy else None, cfg.foot_height_threshold,
                                                  dt, cfg.joint_limit_tolerance, sources[i:i + cfg.batch_size]))
            per = {k: torch.cat([p[k] for p in parts]) for k in parts[0]}
            summary = _summarise(per, cfg.bootstrap, cfg.bootstrap_seed)
            row.update({k: v for k, v in summary.items() if not k.startswith("_")})
            for c in ci_columns():
                row.setdefault(c, float("nan"))
            row[PER_WINDOW] = {"take": takes, **{k: v.tolist() for k, v in per.items()}}
            rows.append(row)
    return rows


# ----------------------------------------------------------------------------- tables
def table_rows(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows without their per-window values (:data:`PER_WINDOW`): one scalar per column."""
    return [{k: v for k, v in r.items() if k != PER_WINDOW} for r in rows]


MARKDOWN_COLUMNS = ("gait", "length", "sequences", *MARKDOWN_METRICS)

def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.4f}"
    return str(v)


def markdown_table(rows: list[dict[str, Any]], columns: Sequence[str] | None = None) -> str:
    columns = list(columns or rows[0].keys())
    return "\n".join(pipe_table(columns, ([_fmt(r.get(c, "")) for c in columns] for r in rows)))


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
    if not rows:
        raise ValueError("write_tables: no rows")
    rows = table_rows(rows)
    out_dir = Path(out_dir)
    cols = list(rows[0].keys())
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()})
    csv_path = atomic_write_text(out_dir / f"{name}.csv", buf.getvalue())
    md = (f"# In-between benchmark ({model_name})\n\nMetres (foot skating in m/s); '–': no test window that long.\n\n"
          + markdown_table(rows, [c for c in MARKDOWN_COLUMNS if c in cols]) + "\n\n" + table_one(rows, model_name)
          + "\n\nEvery metric and its 95 % bootstrap interval over test windows is in the CSV.\n")
    md_path = atomic_write_text(out_dir / f"{name}.md", md)
    return csv_path, md_path
