"""Prefect task: the report of a profile, from Table I and the evaluation flow's outputs.

Writes ``<reports_dir>/<profile>/report.{md,html,json}`` with the figures and
tables (atomically: a failed build leaves the previous report), and logs the
report, its tables and its provenance to MLflow.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mlflow.tracking import MlflowClient
from prefect import task

from quadgen.evaluation.amp_report import AmpReportInputs, build_amp_report
from quadgen.reports.paper_report import STANDING_NOTES, make_figures, report_inputs
from quadgen.reports.report import build_report
from quadgen.stages.config import QuadgenConfig
from quadgen.utils.io import atomic_write_json, file_sha256
from tasks import stage, tracking
from tasks.results import AmpReportBuild, EvaluationRun, ReportBuild, Table1Run


@task(name="build_report", retries=1, retry_condition_fn=stage.retry_transient)
def build_report_task(cfg: QuadgenConfig, table1: Table1Run | None, evaluation: EvaluationRun,
                      parent_run_id: str) -> ReportBuild:
    amp = evaluation.amp
    manifest = json.loads((Path(amp.dataset_dir) / "manifest.json").read_text())
    key = report_key(cfg, table1, evaluation, manifest["content_hash"])
    cached = cached_report(cfg, key)
    if cached is not None:  # the same inputs rendered before, and the report is still there unchanged
        return cached
    with tracking.stage_run(cfg, "report", "build_report", parent_run_id) as run_id:
        figure_dir = cfg.stage_dir("report") / "figures"
        figures = make_figures(evaluation.results, figure_dir, amp.generated_dir, amp.policies,
                               filmstrip_gaits=cfg.report.filmstrip_gaits, filmstrip_method=cfg.report.filmstrip_method,
                               robot=cfg.data.robot)
        provenance = {
            "git_commit": tracking.git_commit(), "machine": tracking.machine_line(),
            "config_hash": cfg.section_hash(), "profile": cfg.profile,
            "data_manifest_hash": manifest["content_hash"],
            "mlflow_parent_run": parent_run_id, "mlflow_report_run": run_id,
            "mlflow_amp_comparison_run": evaluation.comparison_run_id,
            "mlflow_table1_run": table1.mlflow_run_id if table1 else None,
            "mlflow_evaluation_runs": {f"{r['gait']}-{r['arm']}-s{r['seed']}-{r['simulator']}": r["mlflow_run_id"]
                                       for r in evaluation.results},
            "policies": amp.policies,
        }
        notes = list(STANDING_NOTES)
        if cfg.profile == "smoke":
            notes.insert(0, "Smoke profile: every stage runs end to end on tiny budgets; the numbers show that the "
                            "pipeline works, not what the method achieves.")
        inputs = report_inputs(cfg.profile, table1.table_data if table1 else None, evaluation.comparison_rows,
                               figures, manifest, provenance, notes, mlflow_ui_url=_mlflow_ui_url(cfg),
                               evaluations=evaluation.results)
        extra = {}
        for name in ("table1.md", "table1.csv", "table1.tex"):
            src = Path((table1.table if table1 else {}).get(name.split(".")[1], ""))
            if src.is_file():
                extra[name] = src
        result = build_report(inputs, cfg.reports_dir(), extra_files=extra)
        tracking.log_artifact(run_id, result.out_dir, "report")
        for name, rows in result.tables.items():
            tracking.log_table(run_id, rows, f"tables/{name}.json")
        tracking.log_dict(run_id, provenance, "report/provenance.json")
        tracking.log_metrics(run_id, {"figures": len(result.figures), "tables": len(result.tables)})
    done = ReportBuild(markdown=str(result.markdown), html=str(result.html), json=str(result.json),
                       figures={str(k): v for k, v in result.figures.items()}, tables=list(result.tables),
                       mlflow_run_id=run_id)
    record_report(cfg, key, done)
    return done


def _mlflow_ui_url(cfg: QuadgenConfig) -> str:
    """Run ids link to the tracking server, or to the one ``quadgen services up`` serves the local store with."""
    uri = cfg.tracking_uri()
    return uri.rstrip("/") if uri.startswith(("http://", "https://")) else cfg.services.mlflow_url()


#: code whose change re-renders the report (besides its inputs)
REPORT_CODE = ("quadgen.reports.paper_report",)


def report_key(cfg: QuadgenConfig, table1: Table1Run | None, evaluation: EvaluationRun, dataset_hash: str) -> str:
    """What the report shows: the report settings, Table I (without the per-run parent id), the
    evaluation's comparison and results, the policies and generated clips, the data and the code."""
    table = dict(table1.table_data if table1 is not None else {})
    table.pop("provenance", None)
    amp = evaluation.amp
    inputs = {
        "table1": json.dumps(table, sort_keys=True, default=str),
        "comparison": json.dumps(evaluation.comparison_rows, sort_keys=True, default=str),
        "results": json.dumps(sorted((r["gait"], r["arm"], r["seed"], r["simulator"], r["dir"], r["mlflow_run_id"])
                                     for r in evaluation.results), default=str),
        "policies": json.dumps(amp.policies, sort_keys=True), "generated": str(amp.generated_dir),
        "dataset": dataset_hash, "reports_dir": str(cfg.reports_dir()),
    }
    return stage.stage_key(cfg, ("report", "profile", "data", "tracking", "services"), inputs,
                           stage.code_fingerprint(*REPORT_CODE))


def cached_report(cfg: QuadgenConfig, key: str) -> ReportBuild | None:
    """The recorded result of the report rendered for ``key``, when its ``report.json`` is still the one written."""
    record = stage.stage_dir(cfg, "report_build", key) / stage.SUCCESS
    if not record.is_file():
        return None
    doc = json.loads(record.read_text())
    written = Path(doc["result"]["json"])
    if not written.is_file() or file_sha256(written) != doc["report_json_sha256"]:
        return None  # deleted or rebuilt from other inputs since: render again
    print(f"[report] {Path(doc['result']['markdown']).parent}: cached (key {key})", flush=True)
    return ReportBuild(**doc["result"])


def record_report(cfg: QuadgenConfig, key: str, result: ReportBuild) -> None:
    """Remember that ``key`` rendered ``result`` (a stage record: reruns with the same inputs reuse it)."""
    out = stage.stage_dir(cfg, "report_build", key)
    atomic_write_json(out / stage.SUCCESS, {"stage": "report_build", "key": key, "result": result.summary(),
                                            "report_json_sha256": file_sha256(result.json)}, default=str)


def _training_provenance(cfg: QuadgenConfig, policies: dict[str, str]) -> dict[str, dict[str, Any]]:
    """Per policy: its folder, the MLflow run that trained it, and the commit and machine that run recorded."""
    tracking.configure(cfg)
    client = MlflowClient()
    out = {}
    for name, pdir in sorted(policies.items()):
        summary = json.loads((Path(pdir) / stage.SUCCESS).read_text())
        run_id = summary.get("mlflow_run_id")
        commit, machine = None, None
        if run_id:
            try:
                tags = client.get_run(run_id).data.tags
                commit, machine = tags.get("commit"), tracking.machine_line(tags)
            except Exception:  # a store that lost the run: the folder still names the policy
                commit, machine = None, None
        out[name] = {"dir": str(pdir), "key": Path(pdir).name, "mlflow_training_run": run_id,
                     "training_commit": commit, "training_machine": machine, "train_seconds": summary.get("seconds")}
    return out


@task(name="build_amp_report", retries=1, retry_condition_fn=stage.retry_transient)
def build_amp_report_task(cfg: QuadgenConfig, evaluation: EvaluationRun, parent_run_id: str) -> AmpReportBuild:
    """``<reports_dir>/<profile>/amp/``: the mocap / generated / time-scaled comparison, the targets per
    policy, the per-command and perturbation tables, speed-tracking, gait-phase and learning-curve
    figures, provenance (:func:`quadgen.evaluation.amp_report.build_amp_report`)."""
    amp, results = evaluation.amp, evaluation.results
    manifest = json.loads((Path(amp.dataset_dir) / "manifest.json").read_text())
    with tracking.stage_run(cfg, "report", "build_amp_report", parent_run_id) as run_id:
        provenance = {
            "git_commit": tracking.git_commit(), "machine": tracking.machine_line(),
            "config_hash": cfg.section_hash(), "profile": cfg.profile,
            "data_manifest_hash": manifest["content_hash"], "mlflow_parent_run": parent_run_id,
            "mlflow_report_run": run_id, "mlflow_amp_comparison_run": evaluation.comparison_run_id,
            "mlflow_evaluation_runs": {f"{r['gait']}-{r['arm']}-s{r['seed']}-{r['simulator']}": r["mlflow_run_id"]
                                       for r in results},
            "policies": _training_provenance(cfg, amp.policies),
        }
        inputs = AmpReportInputs(profile=cfg.profile, targets=cfg.report.amp_targets,
                                 comparison_rows=evaluation.comparison_rows, manifest=manifest,
                                 provenance=provenance, policies=amp.policies,
                                 generated_dir=amp.generated_dir, robot=cfg.data.robot,
                                 mlflow_ui_url=_mlflow_ui_url(cfg), statistics=cfg.policy_eval.statistics.statistics())
        result, tables = build_amp_report(results, inputs, cfg.stage_dir("report") / "amp_figures",
                                          cfg.reports_dir() / "amp")
        tracking.log_artifact(run_id, result.out_dir, "amp_report")
        for name, rows in result.tables.items():
            tracking.log_table(run_id, rows, f"tables/{name}.json")
        tracking.log_dict(run_id, provenance, "amp_report/provenance.json")
        met, known = tables.targets_met
        tracking.log_metrics(run_id, {"targets_met": met, "targets": known})
    return AmpReportBuild(markdown=str(result.markdown), html=str(result.html), tables=list(result.tables),
                          figures=result.figures, mlflow_run_id=run_id)
