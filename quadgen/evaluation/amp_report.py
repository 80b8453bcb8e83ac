"""The AMP experiment's report (``quadgen report amp``): mocap vs generated vs time-scaled mocap, as plain functions.

From the evaluation results of every policy in every simulator (the dicts that
:func:`quadgen.stages.evaluation.evaluate_trained_policy` returns), this module builds the targets
per policy, the arm verdicts, the per-command and perturbation tables, the speed-tracking figure per
simulator and the rollout figures, and writes the report with :func:`quadgen.reports.report.build_report`.
No Prefect and no MLflow: the task (``tasks.report.build_amp_report_task``) passes in the provenance
it reads from MLflow and logs what :func:`build_amp_report` returns.

It sits in ``evaluation/``, not ``reports/``: it reads the targets of :mod:`quadgen.evaluation.targets`,
and the library order puts evaluation above reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from quadgen.evaluation.targets import AmpTargets, arm_verdicts, per_command_rows, stability_rows, target_rows
from quadgen.reports.figures import plot_speed_tracking
from quadgen.reports.paper_report import STANDING_NOTES, make_figures, report_inputs
from quadgen.reports.report import ReportFigure, ReportResult, ReportSection, build_report


@dataclass(frozen=True)
class AmpTables:
    """The AMP report's own tables, each a list of row dicts (the columns of :mod:`quadgen.evaluation.targets`)."""

    targets: list[dict[str, Any]]
    verdicts: list[dict[str, Any]]
    per_command: list[dict[str, Any]]
    stability: list[dict[str, Any]]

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


def amp_tables(results: Sequence[Mapping[str, Any]], targets: AmpTargets) -> AmpTables:
    """Targets per policy, arm verdicts, per-command and perturbation rows of the evaluation ``results``."""
    return AmpTables(targets=target_rows(results, targets), verdicts=arm_verdicts(results, targets),
                     per_command=per_command_rows(results), stability=stability_rows(results))


def amp_sections(tables: AmpTables, t: AmpTargets) -> list[ReportSection]:
    """The four tables of the AMP report, each with the paragraph that says how to read it."""
    return [
        ReportSection("targets", "Targets per policy",
                      f"In {t.training_simulator} (where the policies trained): mean vx within "
                      f"{t.vx_tolerance:g} m/s of each of the {t.min_commands}+ tracking commands (the worst gap "
                      f"is shown), no fall in any tracking episode, footfall similarity >= "
                      f"{t.min_footfall_similarity:g}, and for tripod the raised foot in contact <= "
                      f"{t.max_raised_foot_contact:g} of the time. Elsewhere: >= {t.min_transfer_survival:g} "
                      "of the episodes survived. 'met' is empty where the value is missing.",
                      tables.targets),
        ReportSection("verdicts", "Which arm is better, and the paper's claim",
                      "Per gait and simulator: targets met per arm, the better arm (most targets met, then the "
                      "smaller worst speed gap), speed-tracking RMSE over every settled step (falls at vx 0) "
                      "and mean survival over pushes, frictions and payload. The claim 'generated motion makes "
                      "AMP track better and more stably' is tested against mocap alone and against the "
                      "time-scaled mocap control, which covers the same speeds without a generator. "
                      "Seeds are counted per arm; with one seed there is no spread to judge a difference by.",
                      tables.verdicts),
        ReportSection("per_command", "Per-command tracking",
                      "Each tracking command held for the whole episode; mean vx over settled steps with fallen "
                      "steps at 0 (mean_vx_alive: living steps only), gap = |mean vx - command|.", tables.per_command),
        ReportSection("stability", "Perturbations",
                      "At the middle tracking command: scheduled lateral pushes of a fixed velocity change "
                      "(survival, recovery within the window), fixed frictions and an added payload (survival).",
                      tables.stability),
    ]


def amp_figures(results: Sequence[Mapping[str, Any]], tables: AmpTables, inputs: AmpReportInputs,
                figure_dir: Path) -> list[ReportFigure]:
    """Speed tracking per simulator (achieved vs commanded vx), then the rollout and learning-curve figures."""
    tolerance = inputs.targets.vx_tolerance
    figures = [ReportFigure(plot_speed_tracking(tables.per_command, figure_dir / f"speed_tracking_{sim}.png", sim,
                                                tolerance),
                            f"Achieved mean vx against the command in {sim} (fallen steps count as 0), "
                            f"per gait and data arm; gray band: the ±{tolerance:g} m/s target.")
               for sim in sorted({r["simulator"] for r in tables.per_command})]
    figures += make_figures(results, figure_dir, inputs.generated_dir, dict(inputs.policies),
                            filmstrip_gaits=(), robot=inputs.robot)
    return figures


def build_amp_report(results: Sequence[Mapping[str, Any]], inputs: AmpReportInputs, figure_dir: str | Path,
                     out_dir: str | Path) -> tuple[ReportResult, AmpTables]:
    """Write the AMP report into ``out_dir`` (figures drawn into ``figure_dir`` first); returns what was
    written and the tables it shows."""
    tables = amp_tables(results, inputs.targets)
    figures = amp_figures(results, tables, inputs, Path(figure_dir))
    report = report_inputs(inputs.profile, None, inputs.comparison_rows, figures, dict(inputs.manifest),
                           dict(inputs.provenance), [n for n in STANDING_NOTES if "Table I" not in n],
                           mlflow_ui_url=inputs.mlflow_ui_url, evaluations=list(results))
    report.title = f"quadgen AMP experiment: mocap vs generated vs time-scaled mocap ({inputs.profile} profile)"
    report.sections = amp_sections(tables, inputs.targets)
    report.show_table1 = False
    return build_report(report, out_dir), tables
