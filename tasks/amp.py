"""Prefect tasks of the AMP flow: one tracked, resumable, cached training per (gait, arm, seed).

A policy trains in ``<run_root>/<profile>/amp/<key>.partial/`` (checkpoints
every ``amp.save_interval`` iterations), so a killed run resumes from its
last checkpoint with the iteration count continued; only a finished policy
becomes ``<key>/``. Its MLflow run gets every training scalar as it happens
(rsl-rl's scalars through :class:`quadgen.rl.mlflow_writer.MlflowLogWriter`),
the policy document, the learning curves, and the exported TorchScript and
ONNX policies, registered as ``<prefix>-policy-<gait>-<arm>-<profile>``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import mlflow
import numpy as np
import torch
from prefect import task

from quadgen.rl.export import load_policy
from quadgen.rl.mlflow_writer import MlflowLogWriter
from quadgen.sim.observations import POLICY_OBS_DIM
from quadgen.stages.config import ARMS_FROM_GENERATED, QuadgenConfig
from quadgen.stages.data_prep import load_dataset
from quadgen.stages.policy import PolicyJob, train_policy
from quadgen.training.runtime import torch_threads
from tasks import stage, tracking, training
from tasks.generator import MODEL_CODE

#: The stage runs quadgen.stages.policy.train_policy; its key covers that module's import closure.
AMP_CODE = ("quadgen.stages.policy",)


def policy_key(cfg: QuadgenConfig, job: PolicyJob, dataset_dir: str, generated_dir: str | None) -> str:
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    inputs = {"dataset": manifest["content_hash"], "job": json.dumps([job.gait, job.arm, job.seed])}
    if job.arm in ARMS_FROM_GENERATED and generated_dir:
        inputs["generated"] = Path(generated_dir).parent.name  # the generated stage's own content key
    # the gait's own environment (amp.env with amp.env_by_gait.<gait> merged): another gait's overrides
    # leave this key alone, and a gait without any keeps the key it had before the section existed
    amp = cfg.amp.for_gait(job.gait).model_dump(mode="json")
    amp.pop("env_by_gait")
    if job.arm != "timescaled":
        amp.pop("timescale_factors")  # only the time-scaled control reads them
    for fanout in ("gaits", "arms", "seeds", "seeds_by_gait", "max_workers", "generated_per_gait", "generated_frames"):
        amp.pop(fanout)  # which other policies run, and how many at once, does not change this one
    inputs["amp"] = json.dumps(amp, sort_keys=True)
    return stage.stage_key(cfg, ("profile",), inputs, stage.code_fingerprint(*AMP_CODE))


def policy_torch_threads(amp) -> int | None:
    """torch's threads for a policy's update: as many as its MuJoCo stepping threads (``amp.env.num_threads``),
    so that ``amp.max_workers`` policies side by side use one core each instead of each taking every core
    (unset: torch's default, every core)."""
    n = amp.env.model_dump().get("num_threads")
    return int(n) if n is not None else None


def mujoco_threads(amp) -> str:
    """MuJoCo's stepping threads for the policy's env (``amp.env.num_threads``; unset: every CPU)."""
    n = amp.env.model_dump().get("num_threads")
    return str(int(n)) if n is not None else f"all ({os.cpu_count()})"


@task(name="train_policy", cache_key_fn=stage.prefect_cache_key("amp"), persist_result=True,
      retries=1, retry_condition_fn=stage.retry_transient, task_run_name="train_policy-{job.gait}-{job.arm}-s{job.seed}")
def train_policy_task(cfg: QuadgenConfig, key: str, job: PolicyJob, dataset_dir: str, generated_dir: str | None,
                      parent_run_id: str) -> str:
    amp = cfg.amp.for_gait(job.gait)  # the gait's environment: what this policy trains on, logged as such

    def build(work: Path) -> dict[str, Any]:
        dataset = load_dataset(dataset_dir)
        with torch_threads(policy_torch_threads(amp)), training.resumable_stage_run(cfg, "amp", f"train_policy-{job.name}", parent_run_id, work,
                                          tags={"gait": job.gait, "arm": job.arm, "seed": job.seed,
                                                "quadgen.machine.mujoco_threads": mujoco_threads(amp)}
                                          ) as (run_id, resumed):
            if not resumed:
                tracking.log_params({"gait": job.gait, "arm": job.arm, "seed": job.seed, "dataset_dir": dataset_dir,
                                     "generated_dir": generated_dir or "",
                                     "output_dir": str(stage.stage_dir(cfg, "amp", key))}
                                    | tracking.flatten({"amp": amp.model_dump(mode="json")}), run_id)
            writer = MlflowLogWriter(run_id=run_id, tracking_uri=cfg.tracking_uri(), prefix="rl")
            doc = train_policy(job, dataset, cfg.amp, work, generated_dir=generated_dir, writer=writer)
            writer.stop()
            tracking.log_metrics(run_id, {"iterations_done": doc["iterations_done"],
                                          "expert.clips": doc["expert"]["clips"],
                                          "expert.generated_clips": doc["expert"]["generated_clips"],
                                          "expert.seconds": doc["expert"]["seconds"]})
            log_policy(cfg, run_id, job, work)
        return {"mlflow_run_id": run_id, "iterations_done": doc["iterations_done"]}

    out, _, _ = stage.run_resumable_stage(cfg, "amp", key, build, keep=None)
    return str(out)


def log_policy(cfg: QuadgenConfig, run_id: str, job: PolicyJob, work: Path) -> None:
    """The policy document, curves and exported files as artifacts; the TorchScript actor as a registered model."""
    tracking.log_artifact(run_id, work / "policy.json", "policy")
    if (work / "history.json").exists():
        tracking.log_artifact(run_id, work / "history.json", "policy")
    tracking.log_artifact(run_id, work / "export", "policy/export")
    if not cfg.tracking.register_models:
        return
    policy = load_policy(work / "export" / "policy.pt")
    example = np.zeros((1, POLICY_OBS_DIM), dtype=np.float32)

    signature = mlflow.models.infer_signature(example, policy(torch.as_tensor(example)).numpy())
    with mlflow.start_run(run_id=run_id, nested=mlflow.active_run() is not None):
        # A model from code (no cloudpickled class): loading runs mlflow_code/policy_model.py on the TorchScript.
        mlflow.pyfunc.log_model(
            name="policy", python_model=str(MODEL_CODE / "policy_model.py"),
            artifacts={"torchscript": str(work / "export" / "policy.pt")},
            signature=signature, input_example=example, pip_requirements=["torch==2.13.0", "numpy==2.4.6"],
            registered_model_name=f"{cfg.tracking.experiment_prefix}-policy-{job.gait}-{job.arm}-{cfg.profile}")
