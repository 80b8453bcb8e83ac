"""Prefect tasks of the data-prep flow: retarget, build the dataset, log it.

The compute tasks are cached on (config sections, input file hashes, code
hash) and write content-addressed directories (:mod:`tasks.stage`); the
logging task always runs, so every flow run has its MLflow record even when
all the work came from the cache.
"""

from __future__ import annotations

import json
from pathlib import Path

from prefect import task

from quadgen.stages import data_prep as pipeline
from quadgen.stages.config import QuadgenConfig
from tasks import stage, tracking

#: Entry modules of the data stages (their import closure is the code in the key).
DATA_CODE = ("quadgen.stages.data_prep",)


def retarget_key(cfg: QuadgenConfig) -> str:
    inputs = {"takes": pipeline.fingerprint(pipeline.take_files(cfg))}
    return stage.stage_key(cfg, ("data",), inputs, stage.code_fingerprint(*DATA_CODE))


def dataset_key(cfg: QuadgenConfig, retarget_dir: str) -> str:
    inputs = {
        "retarget": Path(retarget_dir).name,
        "robot_clips": pipeline.fingerprint(pipeline.robot_clip_files(cfg)),
        # the gate reads its yaw range from amp.env, outside the data section
        "feasibility": pipeline.feasibility_config(cfg).to_mapping(),
    }
    return stage.stage_key(cfg, ("data",), inputs, stage.code_fingerprint(*DATA_CODE))


@task(name="retarget", cache_key_fn=stage.prefect_cache_key("retarget"), persist_result=True, retries=1,
      retry_condition_fn=stage.retry_transient)
def retarget_task(cfg: QuadgenConfig, key: str) -> str:
    out, _, _ = stage.run_stage(cfg, "retarget", key, lambda tmp: pipeline.retarget_stage(cfg, tmp))
    return str(out)


@task(name="build_dataset", cache_key_fn=stage.prefect_cache_key("dataset"), persist_result=True, retries=1,
      retry_condition_fn=stage.retry_transient)
def dataset_task(cfg: QuadgenConfig, key: str, retarget_dir: str) -> str:
    out, _, _ = stage.run_stage(
        cfg, "dataset", key, lambda tmp: pipeline.dataset_stage(cfg, Path(retarget_dir), tmp)
    )
    return str(out)


@task(name="log_data_prep", retries=2, retry_delay_seconds=1)
def log_data_prep_task(cfg: QuadgenConfig, parent_run_id: str, retarget_dir: str, dataset_dir: str) -> str:
    """Log the data prep (parameters, tables, figures, the dataset) to its own MLflow run; returns the run id."""
    retarget_dir_p, dataset_dir_p = Path(retarget_dir), Path(dataset_dir)
    quality = json.loads((retarget_dir_p / "quality.json").read_text())
    manifest = json.loads((dataset_dir_p / "manifest.json").read_text())
    gait_table = json.loads((dataset_dir_p / "gait_labels.json").read_text())
    with tracking.stage_run(cfg, "data_prep", "data_prep", parent_run_id) as run_id:
        tracking.log_params(tracking.flatten({"data": cfg.data.model_dump(mode="json")}), run_id)
        tracking.log_table(run_id, quality, "tables/retarget_quality.json")
        tracking.log_table(run_id, pipeline.manifest_rows(manifest), "tables/manifest.json")
        tracking.log_table(run_id, gait_table, "tables/gait_labels.json")
        tracking.log_dict(run_id, manifest, "manifest.json")
        gate = json.loads((dataset_dir_p / "feasibility_gate.json").read_text())
        tracking.log_table(run_id, gate["clips"], "tables/feasibility_gate.json")
        tracking.log_dict(run_id, gate, "feasibility_gate.json")
        tracking.log_artifact(run_id, dataset_dir_p / "feasibility_gate.csv", "tables")
        tracking.log_artifact(run_id, dataset_dir_p / "feasibility_gate.md", "tables")
        tracking.log_metrics(run_id, pipeline.manifest_metrics(manifest) | pipeline.quality_metrics(quality)
                             | gate["metrics"])
        for figure in sorted((dataset_dir_p / "figures").glob("*.png")):
            tracking.log_artifact(run_id, figure, "figures")
        tracking.log_artifact(run_id, retarget_dir_p / "a1_comparison.json", "tables")
        if cfg.tracking.log_artifacts:
            tracking.log_artifact(run_id, dataset_dir_p, "dataset")
            tracking.log_artifact(run_id, retarget_dir_p / "quality.csv", "tables")
    return run_id
