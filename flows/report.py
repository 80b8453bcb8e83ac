"""Report flow: Table I, the AMP comparison in both simulators, the figures, one report.

``quadgen report build --profile smoke`` / ``quadgen run report``. Every
stage it needs is cached, so on a finished profile this only redraws.
"""

from __future__ import annotations

from prefect import flow

from flows.evaluate import evaluate_flow
from flows.table1 import table1_flow
from flows.train_amp import train_amp_flow
from quadgen.stages.config import QuadgenConfig, load_config
from tasks import tracking
from tasks.report import build_report_task
from tasks.results import EvaluationRun, ReportBuild, Table1Run


@flow(name="report", log_prints=True, validate_parameters=False)
def report_flow(cfg: QuadgenConfig | None = None, parent_run_id: str | None = None,
                table1: Table1Run | None = None, evaluation: EvaluationRun | None = None) -> ReportBuild:
    cfg = cfg or load_config("smoke")
    with tracking.parent_run(cfg, "report", parent_run_id) as run_id:
        table1 = table1 or table1_flow(cfg, parent_run_id=run_id)
        if evaluation is None:
            amp = train_amp_flow(cfg, parent_run_id=run_id, generator_dir=table1.generator_dir,
                                 dataset_dir=table1.dataset_dir)
            evaluation = evaluate_flow(cfg, parent_run_id=run_id, amp=amp)
        return build_report_task(cfg, table1, evaluation, run_id)
