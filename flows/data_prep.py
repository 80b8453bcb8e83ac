"""Data prep flow: real dog mocap -> retargeted robot clips -> gait-labelled dataset.

Outputs (``<run_root>/<profile>/``): ``retarget/<key>/`` (clips, quality table)
and ``dataset/<key>/`` (segments per gait and split, ``manifest.json``, gait
diagrams). A rerun with unchanged inputs is served from the cache.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from prefect import flow

from quadgen.stages.config import QuadgenConfig, load_config
from quadgen.utils.io import atomic_dir
from tasks import data_prep as t
from tasks import tracking
from tasks.results import DataPrepRun


@flow(name="data_prep", log_prints=True, validate_parameters=False)
def data_prep_flow(cfg: QuadgenConfig | None = None, out_dir: str | None = None,
                   parent_run_id: str | None = None) -> DataPrepRun:
    cfg = cfg or load_config("smoke")
    started = time.time()
    with tracking.parent_run(cfg, "data_prep", parent_run_id) as run_id:
        return _run(cfg, out_dir, run_id, started)


def _run(cfg: QuadgenConfig, out_dir: str | None, parent_run_id: str, started: float) -> DataPrepRun:
    retarget_dir = t.retarget_task(cfg, t.retarget_key(cfg))
    dataset_dir = t.dataset_task(cfg, t.dataset_key(cfg, retarget_dir), retarget_dir)
    data_prep_run_id = t.log_data_prep_task(cfg, parent_run_id, retarget_dir, dataset_dir)
    seconds = round(time.time() - started, 2)
    exported = None
    if out_dir:
        with atomic_dir(Path(out_dir)) as tmp:
            shutil.copytree(dataset_dir, tmp, dirs_exist_ok=True)
        exported = str(Path(out_dir).resolve())
    tracking.log_metrics(parent_run_id, {"data_prep_seconds": seconds})
    return DataPrepRun(retarget_dir=retarget_dir, dataset_dir=dataset_dir,
                       manifest=str(Path(dataset_dir) / "manifest.json"), mlflow_run_id=data_prep_run_id,
                       mlflow_parent_run_id=parent_run_id, seconds=seconds, out_dir=exported)


if __name__ == "__main__":
    print(data_prep_flow())
