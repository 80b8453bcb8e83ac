"""Generator flow: data prep (or the caller's dataset), the four networks trained in order, the in-between benchmark.

``quadgen run generator --profile smoke``. Outputs: ``<run_root>/<profile>/generator/<key>/``
(``generator.json``, one folder per network with ``model.pt`` and checkpoints,
``evaluation/inbetween.{csv,md}``).
"""

from __future__ import annotations

import time
from prefect import flow

from quadgen.stages.config import QuadgenConfig, load_config
from flows.data_prep import data_prep_flow
from tasks import generator as g
from tasks import tracking
from tasks.results import GeneratorRun


@flow(name="generator", log_prints=True, validate_parameters=False)
def train_generator_flow(cfg: QuadgenConfig | None = None, parent_run_id: str | None = None,
                         dataset_dir: str | None = None) -> GeneratorRun:
    """``dataset_dir``: the dataset of a data prep the caller already ran (a flow passes its result
    down instead of re-entering data prep); None runs data prep here."""
    cfg = cfg or load_config("smoke")
    with tracking.parent_run(cfg, "generator", parent_run_id) as run_id:
        return _run(cfg, run_id, dataset_dir)


def _run(cfg: QuadgenConfig, parent_run_id: str, dataset_dir: str | None) -> GeneratorRun:
    started = time.time()
    if dataset_dir is None:
        dataset_dir = data_prep_flow(cfg, parent_run_id=parent_run_id).dataset_dir
    key = g.generator_key(cfg, dataset_dir)
    generator_dir = g.train_generator_task(cfg, key, dataset_dir, parent_run_id)
    evaluation = g.evaluate_generator_task(cfg, generator_dir, dataset_dir, parent_run_id)
    seconds = round(time.time() - started, 2)
    tracking.log_metrics(parent_run_id, {"generator_flow_seconds": seconds})
    return GeneratorRun(dataset_dir=dataset_dir, generator_dir=generator_dir, evaluation_csv=evaluation.csv,
                        evaluation_markdown=evaluation.markdown, evaluation_rows=evaluation.rows,
                        evaluation_run_id=evaluation.mlflow_run_id, mlflow_parent_run_id=parent_run_id,
                        seconds=seconds)


if __name__ == "__main__":
    print(train_generator_flow())
