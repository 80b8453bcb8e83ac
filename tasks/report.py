"""Prefect task: the report of a profile, from Table I and the evaluation flow's outputs.

Writes ``<reports_dir>/<profile>/report.{md,html,json}`` with the figures and
tables (atomically: a failed build leaves the previous report), and logs the
report, its tables and its provenance to MLflow.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from prefect import task

from quadgen.config import QuadgenConfig
from tasks import stage, tracking


@task(name="build_report", retries=1, retry_condition_fn=stage.retry_transient)
def build_report_task(cfg: QuadgenConfig, table1: dict[str, Any] | None, evaluation: dict[str, Any],
                      parent_run_id: str) -> dict[str, Any]:
    from quadgen.reports.paper_report import STANDING_NOTES, make_figures, report_inputs
    from quadgen.reports.report import build_report

    amp = evaluation["amp"]
    manifest = json.loads((Path(amp["dataset_dir"]) / "manifest.json").read_text())
    key = report_key(cfg, table1, evaluation, manifest["content_hash"])
    cached = cached_report(cfg, key)
    if cached is not None:  # the same inputs rendered before, and the report is still there unchanged
        return cached
    with tracking.stage_run(cfg, "report", "build_report", parent_run_id) as run_id:
        figure_dir = cfg.stage_dir("report") / "figures"
        figures = make_figures(evaluation["results"], figure_dir, amp.get("generated_dir"), amp["policies"],
                               filmstrip_gaits=cfg.report.filmstrip_gaits, filmstrip_method=cfg.report.filmstrip_method,
                               robot=cfg.data.robot)
        provenance = {
            "git_commit": tracking.git_commit(), "config_hash": cfg.section_hash(), "profile": cfg.profile,
            "data_manifest_hash": manifest["content_hash"],
            "mlflow_parent_run": parent_run_id, "mlflow_report_run": run_id,
            "mlflow_amp_comparison_run": evaluation["comparison_run_id"],
            "mlflow_table1_run": (table1 or {}).get("mlflow_run_id"),
            "mlflow_evaluation_runs": {f"{r['gait']}-{r['arm']}-s{r['seed']}-{r['simulator']}": r["mlflow_run_id"]
                                       for r in evaluation["results"]},
            "policies": amp["policies"],
        }
        notes = list(STANDING_NOTES)
        if cfg.profile == "smoke":
            notes.insert(0, "Smoke profile: every stage runs end to end on tiny budgets; the numbers show that the "
                            "pipeline works, not what the method achieves.")
        uri = cfg.tracking_uri()
        # Run ids link to the tracking server, or to the one `quadgen services up` serves the local store with.
        ui = uri.rstrip("/") if uri.startswith(("http://", "https://")) else cfg.services.mlflow_url()
        inputs = report_inputs(cfg.profile, (table1 or {}).get("table_data"), evaluation["comparison_rows"],
                               figures, manifest, provenance, notes, mlflow_ui_url=ui,
                               evaluations=evaluation["results"])
        extra = {}
        for name in ("table1.md", "table1.csv", "table1.tex"):
            src = Path((table1 or {}).get("table", {}).get(name.split(".")[1], ""))
            if src.is_file():
                extra[name] = src
        result = build_report(inputs, cfg.reports_dir(), extra_files=extra)
        tracking.log_artifact(run_id, result.out_dir, "report")
        for name, rows in result.tables.items():
            tracking.log_table(run_id, rows, f"tables/{name}.json")
        tracking.log_dict(run_id, provenance, "report/provenance.json")
        tracking.log_metrics(run_id, {"figures": len(result.figures), "tables": len(result.tables)})
    done = {"markdown": str(result.markdown), "html": str(result.html), "json": str(result.json),
            "figures": {str(k): v for k, v in result.figures.items()}, "tables": list(result.tables),
            "mlflow_run_id": run_id}
    record_report(cfg, key, done)
    return done


#: code whose change re-renders the report (besides its inputs)
REPORT_CODE = ("quadgen.reports.paper_report",)


def report_key(cfg: QuadgenConfig, table1: dict[str, Any] | None, evaluation: dict[str, Any],
               dataset_hash: str) -> str:
    """What the report shows: the report settings, Table I (without the per-run parent id), the
    evaluation's comparison and results, the policies and generated clips, the data and the code."""
    table = dict((table1 or {}).get("table_data") or {})
    table.pop("provenance", None)
    amp = evaluation["amp"]
    inputs = {
        "table1": json.dumps(table, sort_keys=True, default=str),
        "comparison": json.dumps(evaluation["comparison_rows"], sort_keys=True, default=str),
        "results": json.dumps(sorted((r["gait"], r["arm"], r["seed"], r["simulator"], r["dir"], r["mlflow_run_id"])
                                     for r in evaluation["results"]), default=str),
        "policies": json.dumps(amp["policies"], sort_keys=True), "generated": str(amp.get("generated_dir")),
        "dataset": dataset_hash, "reports_dir": str(cfg.reports_dir()),
    }
    return stage.stage_key(cfg, ("report", "profile", "data", "tracking", "services"), inputs,
                           stage.code_fingerprint(*REPORT_CODE))


def cached_report(cfg: QuadgenConfig, key: str) -> dict[str, Any] | None:
    """The recorded result of the report rendered for ``key``, when its ``report.json`` is still the one written."""
    from quadgen.utils.io import file_sha256

    record = stage.stage_dir(cfg, "report_build", key) / stage.SUCCESS
    if not record.is_file():
        return None
    doc = json.loads(record.read_text())
    written = Path(doc["result"]["json"])
    if not written.is_file() or file_sha256(written) != doc["report_json_sha256"]:
        return None  # deleted or rebuilt from other inputs since: render again
    print(f"[report] {Path(doc['result']['markdown']).parent}: cached (key {key})", flush=True)
    return doc["result"]


def record_report(cfg: QuadgenConfig, key: str, result: dict[str, Any]) -> None:
    """Remember that ``key`` rendered ``result`` (a stage record: reruns with the same inputs reuse it)."""
    from quadgen.utils.io import atomic_write_json, file_sha256

    out = stage.stage_dir(cfg, "report_build", key)
    atomic_write_json(out / stage.SUCCESS, {"stage": "report_build", "key": key, "result": result,
                                            "report_json_sha256": file_sha256(result["json"])}, default=str)


def _training_provenance(cfg: QuadgenConfig, policies: dict[str, str]) -> dict[str, dict[str, Any]]:
    """Per policy: its folder, the MLflow run that trained it and the commit that run recorded."""
    from mlflow.tracking import MlflowClient

    tracking.configure(cfg)
    client = MlflowClient()
    out = {}
    for name, pdir in sorted(policies.items()):
        summary = json.loads((Path(pdir) / stage.SUCCESS).read_text())
        run_id = summary.get("mlflow_run_id")
        commit = None
        if run_id:
            try:
                commit = client.get_run(run_id).data.tags.get("commit")
            except Exception:  # a store that lost the run: the folder still names the policy
                commit = None
        out[name] = {"dir": str(pdir), "key": Path(pdir).name, "mlflow_training_run": run_id,
                     "training_commit": commit, "train_seconds": summary.get("seconds")}
    return out


@task(name="build_amp_report", retries=1, retry_condition_fn=stage.retry_transient)
def build_amp_report_task(cfg: QuadgenConfig, evaluation: dict[str, Any], parent_run_id: str) -> dict[str, Any]:
    """``<reports_dir>/<profile>/amp/``: the mocap / generated / time-scaled comparison, the targets per
    policy, the per-command and perturbation tables, speed-tracking, gait-phase and learning-curve
    figures, provenance."""
    from quadgen.evaluation.targets import arm_verdicts, per_command_rows, stability_rows, target_rows
    from quadgen.reports.figures import plot_speed_tracking
    from quadgen.reports.paper_report import STANDING_NOTES, make_figures, report_inputs
    from quadgen.reports.report import ReportFigure, ReportSection, build_report

    amp, results = evaluation["amp"], evaluation["results"]
    targets = cfg.report.amp_targets
    manifest = json.loads((Path(amp["dataset_dir"]) / "manifest.json").read_text())
    with tracking.stage_run(cfg, "report", "build_amp_report", parent_run_id) as run_id:
        figure_dir = cfg.stage_dir("report") / "amp_figures"
        commands = per_command_rows(results)
        figures = [ReportFigure(plot_speed_tracking(commands, figure_dir / f"speed_tracking_{sim}.png", sim,
                                                    targets.vx_tolerance),
                                f"Achieved mean vx against the command in {sim} (fallen steps count as 0), "
                                f"per gait and data arm; gray band: the ±{targets.vx_tolerance:g} m/s target.")
                   for sim in sorted({r["simulator"] for r in commands})]
        figures += make_figures(results, figure_dir, amp.get("generated_dir"), amp["policies"],
                                filmstrip_gaits=(), robot=cfg.data.robot)
        training = _training_provenance(cfg, amp["policies"])
        provenance = {
            "git_commit": tracking.git_commit(), "config_hash": cfg.section_hash(), "profile": cfg.profile,
            "data_manifest_hash": manifest["content_hash"], "mlflow_parent_run": parent_run_id,
            "mlflow_report_run": run_id, "mlflow_amp_comparison_run": evaluation["comparison_run_id"],
            "mlflow_evaluation_runs": {f"{r['gait']}-{r['arm']}-s{r['seed']}-{r['simulator']}": r["mlflow_run_id"]
                                       for r in results},
            "policies": training,
        }
        t = targets
        checked = target_rows(results, targets)
        sections = [
            ReportSection("targets", "Targets per policy",
                          f"In {t.training_simulator} (where the policies trained): mean vx within "
                          f"{t.vx_tolerance:g} m/s of each of the {t.min_commands}+ tracking commands (the worst gap "
                          f"is shown), no fall in any tracking episode, footfall similarity >= "
                          f"{t.min_footfall_similarity:g}, and for tripod the raised foot in contact <= "
                          f"{t.max_raised_foot_contact:g} of the time. Elsewhere: >= {t.min_transfer_survival:g} "
                          "of the episodes survived. 'met' is empty where the value is missing.",
                          checked),
            ReportSection("verdicts", "Which arm is better, and the paper's claim",
                          "Per gait and simulator: targets met per arm, the better arm (most targets met, then the "
                          "smaller worst speed gap), speed-tracking RMSE over every settled step (falls at vx 0) "
                          "and mean survival over pushes, frictions and payload. The claim 'generated motion makes "
                          "AMP track better and more stably' is tested against mocap alone and against the "
                          "time-scaled mocap control, which covers the same speeds without a generator. "
                          "Seeds are counted per arm; with one seed there is no spread to judge a difference by.",
                          arm_verdicts(results, targets)),
            ReportSection("per_command", "Per-command tracking",
                          "Each tracking command held for the whole episode; mean vx over settled steps with fallen "
                          "steps at 0 (mean_vx_alive: living steps only), gap = |mean vx - command|.", commands),
            ReportSection("stability", "Perturbations",
                          "At the middle tracking command: scheduled lateral pushes of a fixed velocity change "
                          "(survival, recovery within the window), fixed frictions and an added payload (survival).",
                          stability_rows(results)),
        ]
        uri = cfg.tracking_uri()
        ui = uri.rstrip("/") if uri.startswith(("http://", "https://")) else cfg.services.mlflow_url()
        inputs = report_inputs(cfg.profile, None, evaluation["comparison_rows"], figures, manifest, provenance,
                               [n for n in STANDING_NOTES if "Table I" not in n], mlflow_ui_url=ui,
                               evaluations=results)
        inputs.title = f"quadgen AMP experiment: mocap vs generated vs time-scaled mocap ({cfg.profile} profile)"
        inputs.sections = sections
        inputs.show_table1 = False
        result = build_report(inputs, cfg.reports_dir() / "amp")
        tracking.log_artifact(run_id, result.out_dir, "amp_report")
        for name, rows in result.tables.items():
            tracking.log_table(run_id, rows, f"tables/{name}.json")
        tracking.log_dict(run_id, provenance, "amp_report/provenance.json")
        met = [r for r in checked if r["met"] is not None]
        tracking.log_metrics(run_id, {"targets_met": sum(bool(r["met"]) for r in met), "targets": len(met)})
    return {"markdown": str(result.markdown), "html": str(result.html), "tables": list(result.tables),
            "figures": result.figures, "mlflow_run_id": run_id}
