"""AMP report flow: the policies (trained here, or the newest finished ones), both simulators, one report.

``quadgen report amp --profile cpu`` trains what is missing through the AMP
flow (cached) and evaluates every policy; ``--policies latest`` instead takes
the newest finished policy of every gait, arm and seed under the profile's
run folder, whatever code version trained it (each one's training run and
commit are in the report's provenance). Writes ``reports/<profile>/amp/``.
"""

from __future__ import annotations

import dataclasses

from prefect import flow

from flows.data_prep import data_prep_flow
from flows.evaluate import evaluate_flow
from flows.train_amp import train_amp_flow
from quadgen.stages.config import QuadgenConfig, load_config
from quadgen.stages.locate import latest_policies
from tasks import tracking
from tasks.report import build_amp_report_task
from tasks.results import AmpReportBuild, AmpRun


@flow(name="amp_report", log_prints=True, validate_parameters=False)
def amp_report_flow(cfg: QuadgenConfig | None = None, policies: str = "train",
                    parent_run_id: str | None = None) -> AmpReportBuild:
    cfg = cfg or load_config("smoke")
    with tracking.parent_run(cfg, "amp_report", parent_run_id) as run_id:
        if policies == "latest":
            found = latest_policies(cfg)
            dataset_dir = data_prep_flow(cfg, parent_run_id=run_id).dataset_dir
            amp = AmpRun(dataset_dir=dataset_dir, generator_dir=None, generated_dir=None,
                         policies={name: str(d) for name, d in found.items()})
        else:
            amp = train_amp_flow(cfg, parent_run_id=run_id)
        evaluation = evaluate_flow(cfg, parent_run_id=run_id, amp=amp)
        return dataclasses.replace(build_amp_report_task(cfg, evaluation, run_id), mlflow_parent_run_id=run_id)
