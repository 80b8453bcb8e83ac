"""Prefect tasks of the RSMT baseline: retrain it on our data and evaluate it like ours.

RSMT gets the training budget of our generator (``quadgen.stages.config.rsmt_config``
copies it from the profile's ``generator:`` section, overrides included), the
same dataset and split, and the same in-between benchmark.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

from prefect import task

from quadgen.baselines.rsmt import load_rsmt, train_rsmt
from quadgen.metrics.inbetween import evaluate_inbetween
from quadgen.stages.config import QuadgenConfig, rsmt_config
from quadgen.stages.data_prep import load_dataset
from tasks import stage, tracking, training
from tasks.generator import log_evaluation
from tasks.inbetween_eval import cached_inbetween_evaluation
from tasks.results import BenchmarkRun

#: Entry module of the RSMT stage (its import closure is the code in the key).
RSMT_CODE = ("quadgen.baselines.rsmt",)


def rsmt_key(cfg: QuadgenConfig, dataset_dir: str) -> str:
    return training.dataset_stage_key(cfg, ("generator", "rsmt", "seed", "profile"), dataset_dir, RSMT_CODE)


@task(name="train_rsmt", cache_key_fn=stage.prefect_cache_key("rsmt"), persist_result=True,
      retries=1, retry_condition_fn=stage.retry_transient)
def train_rsmt_task(cfg: QuadgenConfig, key: str, dataset_dir: str, parent_run_id: str) -> str:
    rcfg = rsmt_config(cfg)

    def log_outputs(run_id: str, work: Path, dataset: Any) -> None:
        tracking.log_artifact(run_id, work / "rsmt.json")
        for net in ("pae", "cmoe", "sampler"):
            if (work / net / "model.pt").exists():
                tracking.log_artifact(run_id, work / net / "model.pt", f"networks/{net}")

    return training.tracked_training(
        cfg, "rsmt", key, dataset_dir, parent_run_id, {"rsmt": rcfg.to_dict()},
        train=lambda dataset, work, on_metrics: train_rsmt(dataset, rcfg, work, on_metrics=on_metrics),
        log_outputs=log_outputs,
    )


@task(name="evaluate_rsmt", retries=1, retry_condition_fn=stage.retry_transient)
def evaluate_rsmt_task(cfg: QuadgenConfig, rsmt_dir: str, dataset_dir: str, parent_run_id: str,
                       method: str = "rsmt") -> BenchmarkRun:
    """``method``: the Table I method the run is tagged with (``rsmt`` or ``rsmt_corrected``)."""
    done = cached_inbetween_evaluation(  # cached and locked like every stage (issue 25)
        cfg, "rsmt", "evaluate_rsmt", rsmt_dir, Path(rsmt_dir).name, dataset_dir, parent_run_id,
        lambda bcfg: evaluate_inbetween(load_rsmt(rsmt_dir).as_model(), load_dataset(dataset_dir), bcfg),
        "inbetween", "RSMT", functools.partial(log_evaluation, method=method), code=("quadgen.baselines.rsmt",))
    return BenchmarkRun(rows=done["rows"], csv=done["csv"], markdown=done["markdown"],
                        mlflow_run_id=done["mlflow_run_id"])
