"""The tracked, resumable training stage shared by our generator and the RSMT baseline."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any, Callable, Iterator

from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient

from quadgen.stages.config import QuadgenConfig
from quadgen.stages.data_prep import load_dataset
from quadgen.utils.io import atomic_write_json
from tasks import stage, tracking


def dataset_stage_key(cfg: QuadgenConfig, sections: tuple[str, ...], dataset_dir: str, code: tuple[str, ...]) -> str:
    """Stage key of a training on a dataset: config sections + the dataset's content hash + code."""
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    return stage.stage_key(cfg, sections, {"dataset": manifest["content_hash"]}, stage.code_fingerprint(*code))


RUN_MARKER = "_MLFLOW_RUN.json"


@contextlib.contextmanager
def resumable_stage_run(cfg: QuadgenConfig, flow: str, stage_name: str, parent_run_id: str | None,
                        work: Path, tags: dict[str, Any] | None = None) -> Iterator[tuple[str, bool]]:
    """The MLflow run of a resumable stage working in ``work``; yields (run id, resumed).

    The run id is kept in ``work/_MLFLOW_RUN.json``, so a rerun after a kill
    reopens the same run (the next flow first closed it as KILLED) instead of
    starting a second one: one run holds the stage's whole metric history. The
    reopened run moves under the current flow run, and counts its resumes in
    the ``quadgen.resumes`` tag. A marker naming a run the store no longer has
    starts a new run.
    """
    marker = work / RUN_MARKER
    run = None
    if marker.exists():
        tracking.configure(cfg)
        client = MlflowClient()
        try:
            run = client.get_run(json.loads(marker.read_text())["run_id"])
        except (MlflowException, ValueError, KeyError, OSError):
            run = None
        if run is not None and run.info.lifecycle_stage != "active":
            run = None
    if run is None:
        with tracking.stage_run(cfg, flow, stage_name, parent_run_id, tags=tags) as run_id:
            atomic_write_json(marker, {"run_id": run_id})
            yield run_id, False
        return
    run_id = run.info.run_id
    resumes = int(run.data.tags.get("quadgen.resumes", "0")) + 1
    client.update_run(run_id, status="RUNNING")
    tags = {"quadgen.pid": str(os.getpid()), "quadgen.resumes": str(resumes),
            "quadgen.end_reason": f"resumed ({resumes})"}
    if parent_run_id and run.data.tags.get("mlflow.parentRunId") != parent_run_id:
        tags["mlflow.parentRunId"] = parent_run_id
        tags[f"quadgen.parent_before_resume_{resumes}"] = run.data.tags.get("mlflow.parentRunId", "")
    for k, v in tags.items():
        client.set_tag(run_id, k, v)
    try:
        yield run_id, True
    except BaseException:
        client.set_terminated(run_id, status="FAILED")
        raise
    client.set_terminated(run_id, status="FINISHED")


def tracked_training(
    cfg: QuadgenConfig,
    flow: str,
    key: str,
    dataset_dir: str,
    parent_run_id: str,
    params: dict[str, Any],
    train: Callable[[Any, Path, Callable[[int, dict[str, float]], None]], Path],
    log_outputs: Callable[[str, Path, Any], None],
) -> str:
    """Run ``train(dataset, work_dir, on_metrics) -> doc path`` as a resumable stage with its own MLflow run.

    Per-step records go to MLflow as they come, grouped by network (``cmoe/pos``);
    ``log_outputs(run_id, work_dir, dataset)`` logs the finished models.
    """
    def build(work: Path) -> dict[str, Any]:
        dataset = load_dataset(dataset_dir)
        method = {"generator": "ours"}.get(flow, flow)
        with resumable_stage_run(cfg, flow, f"train_{flow}", parent_run_id, work,
                                 tags={"method": method}) as (run_id, resumed):
            if not resumed:  # a resumed run has them already (same key, so the same values)
                tracking.log_params(tracking.flatten(params), run_id)
                tracking.log_params({"dataset.content_hash": dataset.content_hash(), "dataset.dir": dataset_dir,
                                     "output_dir": str(stage.stage_dir(cfg, flow, key))}, run_id)

            def on_metrics(step: int, record: dict[str, float]) -> None:
                tracking.log_metrics(run_id, {k: v for k, v in record.items() if not k.endswith("/step")},
                                     step=step)

            train(dataset, work, on_metrics)
            log_outputs(run_id, work, dataset)
        return {"mlflow_run_id": run_id}

    out, _, _ = stage.run_resumable_stage(cfg, flow, key, build)
    return str(out)
