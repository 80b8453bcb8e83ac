"""The paper, end to end: ``quadgen run paper --profile smoke|cpu|paper``.

data prep -> generator (ours) and RSMT retrained, over the Table I seeds ->
Table I -> the generator's in-between clips -> AMP policies (gaits x arms x
seeds, fanned out) -> evaluation in MuJoCo and PyBullet -> the report.

Every stage is cached on config + code + data (``tasks.stage``): a second run
of the same config only re-checks, a changed stage reruns only what depends
on it. Training stages checkpoint as they go and resume after a kill; an
interrupted run's MLflow runs end FAILED (SIGTERM, Ctrl-C) or are closed as
KILLED by the next flow (SIGKILL). One MLflow parent run holds a nested run
per stage.
"""

from __future__ import annotations

import time
from prefect import flow

from flows.data_prep import data_prep_flow
from flows.evaluate import evaluate_flow
from flows.table1 import table1_flow
from flows.train_amp import check_gaits, train_amp_flow
from quadgen.stages.config import QuadgenConfig, load_config
from quadgen.utils.progress import StageProgress
from tasks import tracking
from tasks.report import build_report_task
from tasks.results import PaperRun


@flow(name="paper", log_prints=True, validate_parameters=False)
def paper_flow(cfg: QuadgenConfig | None = None, parent_run_id: str | None = None) -> PaperRun:
    cfg = cfg or load_config("smoke")

    previous = tracking.previous_stage_seconds(cfg, "paper")
    with tracking.parent_run(cfg, "paper", parent_run_id) as run_id:
        started = time.time()
        stamps: dict[str, float] = {}
        progress = StageProgress("paper", ["data_prep", "table1", "amp", "evaluate", "report"], previous)

        def mark(stage: str) -> None:
            progress.done(stage)  # one line per stage with elapsed time and ETA
            stamps[f"seconds.{stage}"] = progress.seconds[stage]

        data = data_prep_flow(cfg, parent_run_id=run_id)
        check_gaits(cfg, data.dataset_dir)  # fail before hours of training, not after
        mark("data_prep")
        table1 = table1_flow(cfg, parent_run_id=run_id, dataset_dir=data.dataset_dir)
        mark("table1")
        amp = train_amp_flow(cfg, parent_run_id=run_id, generator_dir=table1.generator_dir,
                             dataset_dir=table1.dataset_dir)
        mark("amp")
        evaluation = evaluate_flow(cfg, parent_run_id=run_id, amp=amp)
        mark("evaluate")
        report = build_report_task(cfg, table1, evaluation, run_id)
        mark("report")
        seconds = round(time.time() - started, 2)
        tracking.log_metrics(run_id, stamps | {"paper_flow_seconds": seconds})
        return PaperRun(report=report, table1=table1.table, comparison=evaluation.comparison,
                        evaluation_results=evaluation.results, policies=amp.policies, mlflow_parent_run_id=run_id,
                        seconds=seconds)


if __name__ == "__main__":
    print(paper_flow())
