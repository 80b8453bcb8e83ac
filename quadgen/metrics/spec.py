"""The in-between metrics, each described once: the benchmark, Table I, the report and the CSVs read this list.

Paper: "In-between Motion Generation Based Multi-Style Quadruped Robot
Locomotion", Table I (L2 norm of global positions, last frame and whole
clip); the plausibility and style metrics are the paper's other claims
measured on the same test windows (:mod:`quadgen.metrics.inbetween` says how
each is computed).

:data:`INBETWEEN_METRICS` is in the benchmark's column order. Everything that
used to keep its own list of metric names derives it from here:
:data:`METRIC_NAMES` (the benchmark's columns), :data:`CI_METRICS` (those with
a bootstrap interval), :data:`POOLED` (ratios of sums), :data:`MARKDOWN_METRICS`
(the benchmark's Markdown table), :data:`TABLE1_BLOCKS` (the paper's two
blocks of Table I) and :data:`PLAUSIBILITY_BLOCKS` (the blocks below them).
To add a metric: compute it in :func:`quadgen.metrics.inbetween.per_sequence_metrics`
and give it one :class:`MetricSpec` here.

:data:`LOCOMOTION_METRICS` does the same for the AMP comparison of the data arms
(the policy metrics of :mod:`quadgen.metrics.locomotion` and the claims
experiments of :mod:`quadgen.evaluation.claims`): label, unit, direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

__all__ = ["MetricSpec", "INBETWEEN_METRICS", "METRIC_SPECS", "METRIC_NAMES", "CI_METRICS", "POOLED",
           "MARKDOWN_METRICS", "HIGHER_IS_BETTER", "TABLE1_BLOCKS", "PLAUSIBILITY_BLOCKS", "TableBlock",
           "LOCOMOTION_METRICS", "LOCOMOTION_SPECS"]

#: the methods whose last generated frame is the target itself: linear interpolation ends on it, ours
#: spreads its miss back over the transition (``sampler.target_correction: linear``, the setting of every
#: profile; :func:`quadgen.models.sampler.target_correction`), and the ground truth is the target.
ENDPOINT_ON_TARGET = ("lerp", "ours", "ground_truth")


@dataclass(frozen=True)
class MetricSpec:
    """One in-between metric.

    ``name``: its column in the benchmark rows and CSVs. ``label``: how Table I
    and the report name it. ``unit``: of its values ("" for ratios and
    fractions). ``higher_is_better``: the direction every verdict follows
    (:func:`quadgen.metrics.verdict.compare`). ``ci``: the benchmark gives it a
    95 % bootstrap interval (``<name>_ci_lo`` / ``_ci_hi``). ``pooled``: None
    for a mean over test windows, else the (numerator, denominator) per-window
    columns whose sums it is the ratio of. ``by_construction``: the methods
    (:data:`quadgen.vocabulary.METHOD_REGISTRY` names) that score it perfectly
    because of how they are built, not because they learned anything (a method
    whose last frame is set to the target has no last-frame error); their
    value says nothing about the method, so such a comparison is not evidence.
    ``table1``: where Table I shows it (``main``: the paper's two blocks,
    ``plausibility``: the blocks below, None: not at all), ``table1_key`` its
    block key there (the MLflow metric prefix of Table I's runs) and
    ``table1_order`` the block's place. ``markdown``: a column of the
    benchmark's own Markdown table.
    """

    name: str
    label: str
    unit: str
    higher_is_better: bool = False
    ci: bool = False
    pooled: tuple[str, str] | None = None
    by_construction: tuple[str, ...] = ()
    table1: Literal["main", "plausibility"] | None = None
    table1_key: str | None = None
    table1_order: int = 0
    markdown: bool = False


INBETWEEN_METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("l2_pos_last", "last frame", "m", ci=True, by_construction=ENDPOINT_ON_TARGET, table1="main",
               table1_key="last_frame", table1_order=0, markdown=True),
    MetricSpec("l2_pos_mean", "whole clip", "m", ci=True, by_construction=("ground_truth",), table1="main",
               table1_key="whole_clip", table1_order=1, markdown=True),
    MetricSpec("root_err_last", "root error, last frame", "m", by_construction=ENDPOINT_ON_TARGET),
    MetricSpec("root_err_mean", "root error, whole clip", "m", by_construction=("ground_truth",)),
    MetricSpec("target_reach", "target reach (root error / distance)", "", ci=True,
               pooled=("root_err_last", "start_target_distance"), by_construction=ENDPOINT_ON_TARGET,
               table1="plausibility", table1_key="target_reach", table1_order=0, markdown=True),
    MetricSpec("foot_skating", "foot skating, m/s", "m/s", ci=True, pooled=("_foot_sum", "_foot_n"),
               table1="plausibility", table1_key="foot_skating", table1_order=2, markdown=True),
    MetricSpec("foot_skating_gt", "foot skating of the ground truth, m/s", "m/s",
               pooled=("_foot_gt_sum", "_foot_gt_n"), markdown=True),
    MetricSpec("ground_penetration", "ground penetration, m", "m", ci=True, table1="plausibility",
               table1_key="ground_penetration", table1_order=3, markdown=True),
    MetricSpec("ground_penetration_max", "deepest ground penetration, m", "m"),
    MetricSpec("joint_limit_violation_rate", "joint-limit violation rate", "", ci=True, table1="plausibility",
               table1_key="joint_limits", table1_order=4, markdown=True),
    MetricSpec("style_accuracy", "style accuracy (higher is better)", "", higher_is_better=True, ci=True,
               table1="plausibility", table1_key="style_accuracy", table1_order=1, markdown=True),
    MetricSpec("velocity_error", "speed error, m/s", "m/s", ci=True, table1="plausibility",
               table1_key="velocity_error", table1_order=5, markdown=True),
    MetricSpec("start_target_distance", "start-target distance", "m"),
)

#: name -> spec
METRIC_SPECS: dict[str, MetricSpec] = {s.name: s for s in INBETWEEN_METRICS}
#: the benchmark's metric columns, in order
METRIC_NAMES: tuple[str, ...] = tuple(METRIC_SPECS)
#: metrics given a bootstrap confidence interval (per-window means, or pooled ratios)
CI_METRICS: tuple[str, ...] = tuple(s.name for s in INBETWEEN_METRICS if s.ci)
#: pooled metric -> (numerator, denominator) per-window columns
POOLED: dict[str, tuple[str, str]] = {s.name: s.pooled for s in INBETWEEN_METRICS if s.pooled}
#: the metric columns of the benchmark's Markdown table
MARKDOWN_METRICS: tuple[str, ...] = tuple(s.name for s in INBETWEEN_METRICS if s.markdown)
#: metrics where a higher value is better (every other one: lower)
HIGHER_IS_BETTER: tuple[str, ...] = tuple(s.name for s in INBETWEEN_METRICS if s.higher_is_better)


class TableBlock(NamedTuple):
    """A block of Table I: its key, its label, the metric it shows."""

    key: str
    label: str
    metric: str


def _blocks(where: str) -> tuple[TableBlock, ...]:
    specs = sorted((s for s in INBETWEEN_METRICS if s.table1 == where), key=lambda s: s.table1_order)
    return tuple(TableBlock(s.table1_key or s.name, s.label, s.name) for s in specs)


#: Table I's two blocks (the paper's)
TABLE1_BLOCKS: tuple[TableBlock, ...] = _blocks("main")
#: what the paper claims beyond L2 (physically plausible, of the asked style), same layout
PLAUSIBILITY_BLOCKS: tuple[TableBlock, ...] = _blocks("plausibility")


#: The AMP comparison's metrics (mocap vs generated vs control arms), in its row order: the claims experiments
#: (``claims_*``, :mod:`quadgen.evaluation.claims`) first, then the command sweep's locomotion metrics.
LOCOMOTION_METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("claims_track_rmse_vx", "vx RMSE over living settled steps, m/s", "m/s"),
    MetricSpec("claims_track_vx_worst_rmse", "worst per-command vx RMSE, m/s", "m/s"),
    MetricSpec("claims_track_vx_slope", "slope of mean vx over the command", "-", higher_is_better=True),
    MetricSpec("claims_track_vx_slope_error", "|slope - 1|", "-"),
    MetricSpec("claims_fall_rate", "tracking episodes with a fall", "fraction"),
    MetricSpec("claims_push_threshold", "largest lateral push survived, m/s", "m/s", higher_is_better=True),
    MetricSpec("claims_friction_threshold", "lowest friction walked on", "-"),
    MetricSpec("claims_payload_threshold", "heaviest payload carried, kg", "kg", higher_is_better=True),
    MetricSpec("claims_footfall_similarity", "footfall similarity, tracking runs", "0-1", higher_is_better=True),
    MetricSpec("claims_raised_foot_contact_fraction", "raised foot contact fraction", "fraction"),
    MetricSpec("track_rmse_vx", "vx RMSE, m/s", "m/s"),
    MetricSpec("track_rmse_vy", "vy RMSE, m/s", "m/s"),
    MetricSpec("track_rmse_yaw_rate", "yaw-rate RMSE, rad/s", "rad/s"),
    MetricSpec("survival_time_s", "survival, s", "s", higher_is_better=True),
    MetricSpec("fall_rate", "fall rate", "fraction"),
    MetricSpec("footfall_similarity", "footfall similarity", "0-1", higher_is_better=True),
    MetricSpec("torque_mean_abs", "mean |torque|, N m", "N m"),
    MetricSpec("power_mean_W", "mean mechanical power, W", "W"),
    MetricSpec("joint_limit_violation_rate", "joint-limit violations", "fraction of steps"),
    MetricSpec("torque_limit_violation_rate", "torque-limit violations", "fraction of steps"),
)
#: name -> spec of the AMP comparison's metrics
LOCOMOTION_SPECS: dict[str, MetricSpec] = {s.name: s for s in LOCOMOTION_METRICS}
