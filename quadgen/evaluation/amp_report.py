"""The AMP experiment's report (``quadgen report amp``): mocap vs generated vs time-scaled mocap, as plain functions.

From the evaluation results of every policy in every simulator (the dicts that
:func:`quadgen.stages.evaluation.evaluate_trained_policy` returns), this module builds the targets
per policy, the arm verdicts from intervals over seeds (:mod:`quadgen.evaluation.claim_verdicts`), the
per-command and threshold tables, the compute the grid took, the speed-tracking figure per simulator,
the interval figure and the rollout figures, and writes the report with :func:`quadgen.reports.report.build_report`.
No Prefect and no MLflow: the task (``tasks.report.build_amp_report_task``) passes in the provenance
it reads from MLflow and logs what :func:`build_amp_report` returns.

It sits in ``evaluation/``, not ``reports/``: it reads the targets of :mod:`quadgen.evaluation.targets`,
and the library order puts evaluation above reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from quadgen.evaluation.claim_verdicts import claim_verdicts, comparisons_from_results
from quadgen.evaluation.targets import (
    AmpTargets,
    arm_verdicts,
    over_seeds_rows,
    per_command_rows,
    stability_rows,
    target_rows,
)
from quadgen.metrics.config import StatisticsConfig
from quadgen.metrics.spec import LOCOMOTION_SPECS
from quadgen.reports.claim_intervals import plot_claim_intervals
from quadgen.reports.figures import plot_speed_tracking
from quadgen.reports.paper_report import STANDING_NOTES, make_figures, report_inputs
from quadgen.reports.report import ReportFigure, ReportResult, ReportSection, build_report


@dataclass(frozen=True)
class AmpTables:
    """The AMP report's own tables, each a list of row dicts (the columns of :mod:`quadgen.evaluation.targets`
    and, ``claims``, of :func:`quadgen.evaluation.claim_verdicts.claim_verdicts`; ``compute``: one row)."""

    targets: list[dict[str, Any]]
    verdicts: list[dict[str, Any]]
    per_command: list[dict[str, Any]]
    stability: list[dict[str, Any]]
    claims: list[dict[str, Any]]
    compute: list[dict[str, Any]]
    over_seeds: list[dict[str, Any]]
    expert: list[dict[str, Any]] = ()  # type: ignore[assignment]

    @property
    def targets_met(self) -> tuple[int, int]:
        """(targets met, targets with a value): the headline numbers the task logs."""
        known = [r for r in self.targets if r["met"] is not None]
        return sum(bool(r["met"]) for r in known), len(known)


@dataclass(frozen=True)
class AmpReportInputs:
    """What :func:`build_amp_report` reads beyond the evaluation results.

    ``comparison_rows``: the arm comparison (:func:`quadgen.stages.evaluation.comparison_rows`);
    ``manifest``: the dataset manifest; ``provenance``: commit, config hash, MLflow run ids;
    ``policies``: policy name -> directory; ``generated_dir``: the generator's clips (None: no
    generated arm); ``robot``: the rollout figures' robot; ``mlflow_ui_url``: run ids become links."""

    profile: str
    targets: AmpTargets
    comparison_rows: list[dict[str, Any]]
    manifest: Mapping[str, Any]
    provenance: Mapping[str, Any]
    policies: Mapping[str, str]
    generated_dir: str | None
    robot: str
    mlflow_ui_url: str | None = None
    statistics: StatisticsConfig = StatisticsConfig()


#: The claims decided over seeds: tracking, falls, the three stability thresholds (issue 22).
CLAIM_METRICS = ("claims_track_rmse_vx", "claims_fall_rate", "claims_push_threshold", "claims_friction_threshold",
                 "claims_payload_threshold")


def claim_rows(results: Sequence[Mapping[str, Any]], statistics: StatisticsConfig | None = None) -> list[dict[str, Any]]:
    """The verdict table: per gait, simulator, claim (:data:`CLAIM_METRICS`) and control arm (mocap,
    time-scaled), generated - control over seeds with its interval, Holm's correction across gait x
    simulator x claim (one family per control), the verdict and the minimum detectable difference."""
    return claim_verdicts(comparisons_from_results(results, CLAIM_METRICS), statistics)


def compute_rows(results: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The grid's compute: policies and their summed training wall time (each policy's ``train_seconds``
    from its document, counted once), evaluations and their summed wall time (``eval_seconds``)."""
    trained = {(r["gait"], r["arm"], r["seed"]): r.get("train_seconds") for r in results}
    train = [float(v) for v in trained.values() if v is not None]
    evaluated = [float(r["eval_seconds"]) for r in results if r.get("eval_seconds") is not None]
    return [{"policies": len(trained), "policies_with_train_time": len(train),
             "train_hours": sum(train) / 3600.0 if train else None, "evaluations": len(results),
             "evaluations_with_time": len(evaluated), "eval_hours": sum(evaluated) / 3600.0 if evaluated else None}]


def expert_rows(results: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per gait and arm (policy seeds share their expert data): what each arm imitated and what the
    feasibility gate let through (``policy.json``'s ``expert`` block; issue 21). A policy trained before
    the gate recorded its figures gives only its clip count and seconds."""
    rows: dict[tuple[str, str], dict[str, Any]] = {}
    for r in results:
        e = r.get("expert") or {}
        g = e.get("gate") or {}
        key = (r["gait"], r["arm"])
        if key in rows:
            continue
        rows[key] = {"gait": r["gait"], "arm": r["arm"], "expert_clips": e.get("clips"),
                     "expert_seconds": e.get("seconds"), "mocap_clips_passed": g.get("mocap_passed"),
                     "mocap_clips_left_out": "; ".join(g.get("mocap_left_out", [])) or ("-" if g else None),
                     "added_clips_passed": g.get("added_passed"), "added_clips_candidates": g.get("added_candidates"),
                     "added_clips_left_out": len(g.get("added_left_out", [])) if g else None}
    return sorted(rows.values(), key=lambda row: (row["gait"], row["arm"]))


def amp_tables(results: Sequence[Mapping[str, Any]], targets: AmpTargets,
               statistics: StatisticsConfig | None = None) -> AmpTables:
    """Targets per policy, arm verdicts, per-command and threshold rows, the claim verdicts and the compute
    of the evaluation ``results``."""
    return AmpTables(targets=target_rows(results, targets), verdicts=arm_verdicts(results, targets),
                     per_command=per_command_rows(results), stability=stability_rows(results),
                     claims=claim_rows(results, statistics), compute=compute_rows(results),
                     over_seeds=over_seeds_rows(results, (StatisticsConfig() if statistics is None else statistics).alpha),
                     expert=expert_rows(results))


def _hours(v: float | None) -> str:
    return "unknown" if v is None else f"{v:.2f} h"


def amp_sections(tables: AmpTables, t: AmpTargets, statistics: StatisticsConfig | None = None) -> list[ReportSection]:
    """The tables of the AMP report, each with the paragraph that says how to read it."""
    stats = StatisticsConfig() if statistics is None else statistics
    c = tables.compute[0] if tables.compute else {}
    compute = (f"Compute: {c.get('policies', 0)} policies, training wall time {_hours(c.get('train_hours'))} "
               f"(summed over the {c.get('policies_with_train_time', 0)} policies that recorded it); "
               f"{c.get('evaluations', 0)} evaluations, {_hours(c.get('eval_hours'))} of evaluation.")
    # a report of one arm (a unit of the grid) compares nothing: say so instead of an empty table
    claims = tables.claims or [{"verdict": "no comparison: the evaluations hold no generated arm beside a "
                                           "mocap or time-scaled arm of the same gait"}]
    sections = [
        ReportSection("claims", "The paper's claim, decided over policy seeds",
                      f"Per gait, simulator and claim: the generated arm's mean over its policy seeds minus the "
                      f"control arm's (mocap; the time-scaled mocap, which adds speeds without a generator), "
                      f"with its {100 * (1 - stats.alpha):g} % {stats.interval} interval over seeds, the p-value, "
                      f"Holm's correction across gait x simulator x claim (one family per control arm), and "
                      f"'mde': the smallest true difference these seeds detect with power {stats.power:g}. The "
                      "verdict is 'generated better' / 'generated worse' when the Holm-adjusted p-value is at most "
                      f"{stats.alpha:g}, else 'no detectable difference'; an arm with one seed cannot be tested "
                      "and says so. Claims: vx RMSE over living settled steps, fall rate of the tracking "
                      "episodes, the largest push survived, the lowest friction walked on, the heaviest payload "
                      "carried. " + compute,
                      claims),
        ReportSection("over_seeds", "Per gait, arm and simulator, over policy seeds",
                      f"Each policy's number (vx RMSE over living settled steps per tracking command, fall rate of "
                      f"the tracking episodes, the three stability thresholds, footfall similarity) averaged over "
                      f"the arm's policy seeds, with the {100 * (1 - stats.alpha):g} % t interval of that mean "
                      "(lo..hi; empty with one seed).", tables.over_seeds),
        ReportSection("expert", "Expert data per arm and the feasibility gate",
                      "What each arm's policies imitated: the gait's expert mocap clips that passed the gate "
                      "(data.feasibility; those left out are named), the clips the arm adds (generated, "
                      "time-scaled) and how many of them passed the same gate, and the expert seconds in all. "
                      "Empty gate columns: the policy predates the gate's figures in policy.json.",
                      tables.expert),
        ReportSection("targets", "Targets per policy",
                      f"In {t.training_simulator} (where the policies trained): vx RMSE over living settled steps "
                      f"at most {t.vx_tolerance:g} m/s at each of the {t.min_commands}+ tracking commands (the worst "
                      f"is shown), no fall in any tracking episode, footfall similarity >= "
                      f"{t.min_footfall_similarity:g}, and for tripod the raised foot in contact <= "
                      f"{t.max_raised_foot_contact:g} of the time. Elsewhere: >= {t.min_transfer_survival:g} "
                      "of the episodes survived. 'met' is empty where the value is missing.",
                      tables.targets),
        ReportSection("verdicts", "Targets met per arm",
                      "Per gait and simulator: targets met per arm over its seeds and the arm that met most "
                      "(ties: the smaller worst per-command vx RMSE). Whether generated beats a control is the "
                      "verdict table above, not this count.",
                      tables.verdicts),
        ReportSection("per_command", "Per-command tracking",
                      "Each tracking command held for the whole episode by robots that each start and are "
                      "randomised on their own: mean vx and vx RMSE over living settled steps; falls of the "
                      "episodes with the fall rate's Wilson interval (fall_lo..fall_hi), never folded into the "
                      "tracking numbers.", tables.per_command),
        ReportSection("stability", "Stability thresholds",
                      "At the middle tracking command, per policy: the largest lateral push (m/s, sideways in the "
                      "robot's heading) it survives, the lowest friction it walks on, the heaviest payload (kg) it "
                      "carries, each by a search with trials per tested level (a trial succeeds when the robot "
                      "ends on its feet and in its own unperturbed gait, whatever its speed); successes / trials "
                      "and the Wilson interval at the threshold; censored 'below': not even the easiest level "
                      "passed (the threshold shown is that end), 'above': the hardest did.",
                      tables.stability),
        ReportSection("compute", "Compute", compute, tables.compute),
    ]
    return [section for section in sections if section.rows]  # an empty table has nothing to read


def amp_figures(results: Sequence[Mapping[str, Any]], tables: AmpTables, inputs: AmpReportInputs,
                figure_dir: Path) -> list[ReportFigure]:
    """Speed tracking per simulator (achieved vs commanded vx), the claim intervals, then the rollout and
    learning-curve figures."""
    tolerance = inputs.targets.vx_tolerance
    figures = [ReportFigure(plot_speed_tracking(tables.per_command, figure_dir / f"speed_tracking_{sim}.png", sim),
                            f"Achieved mean vx (living settled steps) against the command in {sim}, per gait "
                            f"and data arm, seeds averaged (the targets ask for a vx RMSE of at most "
                            f"{tolerance:g} m/s).")
               for sim in sorted({r["simulator"] for r in tables.per_command})]
    if tables.claims:
        labels = {name: LOCOMOTION_SPECS[name].label for name in CLAIM_METRICS}
        figures.append(ReportFigure(plot_claim_intervals(tables.claims, figure_dir / "claim_intervals.png", labels),
                                    "Generated minus control over policy seeds, one panel per claim: the "
                                    f"{100 * (1 - inputs.statistics.alpha):g} % interval (thick), the family-wise "
                                    "interval (thin), hollow: one seed in an arm (no interval)."))
    figures += make_figures(results, figure_dir, inputs.generated_dir, dict(inputs.policies),
                            filmstrip_gaits=(), robot=inputs.robot)
    return figures


def build_amp_report(results: Sequence[Mapping[str, Any]], inputs: AmpReportInputs, figure_dir: str | Path,
                     out_dir: str | Path) -> tuple[ReportResult, AmpTables]:
    """Write the AMP report into ``out_dir`` (figures drawn into ``figure_dir`` first); returns what was
    written and the tables it shows."""
    tables = amp_tables(results, inputs.targets, inputs.statistics)
    figures = amp_figures(results, tables, inputs, Path(figure_dir))
    report = report_inputs(inputs.profile, None, inputs.comparison_rows, figures, dict(inputs.manifest),
                           dict(inputs.provenance), [n for n in STANDING_NOTES if "Table I" not in n],
                           mlflow_ui_url=inputs.mlflow_ui_url, evaluations=list(results))
    report.title = f"quadgen AMP experiment: mocap vs generated vs time-scaled mocap ({inputs.profile} profile)"
    report.sections = amp_sections(tables, inputs.targets, inputs.statistics)
    report.show_table1 = False
    return build_report(report, out_dir), tables
