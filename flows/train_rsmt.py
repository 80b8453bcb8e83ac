"""RSMT baseline flow: data prep (or the caller's dataset), RSMT retrained on the same data and budget, the same benchmark.

``quadgen run rsmt --profile smoke``. Outputs: ``<run_root>/<profile>/rsmt/<key>/``.
"""

from __future__ import annotations

import time
from prefect import flow

from flows.data_prep import data_prep_flow
from quadgen.stages.config import QuadgenConfig, load_config
from tasks import rsmt as r
from tasks import tracking
from tasks.results import RsmtRun


@flow(name="rsmt", log_prints=True, validate_parameters=False)
def train_rsmt_flow(cfg: QuadgenConfig | None = None, parent_run_id: str | None = None,
                    dataset_dir: str | None = None) -> RsmtRun:
    """``dataset_dir``: the dataset of a data prep the caller already ran; None runs data prep here."""
    cfg = cfg or load_config("smoke")
    with tracking.parent_run(cfg, "rsmt", parent_run_id) as run_id:
        return _run(cfg, run_id, dataset_dir)


def _run(cfg: QuadgenConfig, parent_run_id: str, dataset_dir: str | None) -> RsmtRun:
    started = time.time()
    if dataset_dir is None:
        dataset_dir = data_prep_flow(cfg, parent_run_id=parent_run_id).dataset_dir
    rsmt_dir = r.train_rsmt_task(cfg, r.rsmt_key(cfg, dataset_dir), dataset_dir, parent_run_id)
    evaluation = r.evaluate_rsmt_task(cfg, rsmt_dir, dataset_dir, parent_run_id)
    return RsmtRun(dataset_dir=dataset_dir, rsmt_dir=rsmt_dir, evaluation_csv=evaluation.csv,
                   evaluation_rows=evaluation.rows, evaluation_run_id=evaluation.mlflow_run_id,
                   mlflow_parent_run_id=parent_run_id, seconds=round(time.time() - started, 2))
