"""Prefect tasks of the evaluation flow: each (policy, simulator) evaluated once, cached, tracked.

Output: ``<run_root>/<profile>/evaluation/<key>/`` with ``metrics.json`` and
``rollout.npz``. The MLflow run of an evaluation carries the policy's gait,
arm, seed and simulator, the sweep, episode and stability settings and its
wall time as params, and every locomotion metric (the three stability
thresholds among them).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from prefect import task

from quadgen.stages.config import QuadgenConfig
from quadgen.stages.data_prep import load_dataset
from quadgen.stages.evaluation import evaluate_trained_policy
from tasks import stage, tracking

#: Entry module of the evaluation stage (its import closure is the code in the key).
EVAL_CODE = ("quadgen.stages.evaluation",)


def evaluation_key(cfg: QuadgenConfig, policy_dir: str, sim: str, dataset_dir: str) -> str:
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    inputs = {"policy": Path(policy_dir).name, "simulator": sim, "dataset": manifest["content_hash"]}
    return stage.stage_key(cfg, ("policy_eval",), inputs, stage.code_fingerprint(*EVAL_CODE))


@task(name="evaluate_policy", cache_key_fn=stage.prefect_cache_key("evaluation"), persist_result=True,
      retries=1, retry_condition_fn=stage.retry_transient, task_run_name="evaluate-{sim}")
def evaluate_policy_task(cfg: QuadgenConfig, key: str, policy_dir: str, sim: str, dataset_dir: str,
                         parent_run_id: str) -> dict[str, Any]:
    def build(work: Path) -> dict[str, Any]:
        result = evaluate_trained_policy(cfg, policy_dir, sim, load_dataset(dataset_dir), work)
        name = f"evaluate-{result['gait']}-{result['arm']}-s{result['seed']}-{sim}"
        with tracking.stage_run(cfg, "evaluate", name, parent_run_id,
                                tags={"gait": result["gait"], "arm": result["arm"], "seed": result["seed"],
                                      "simulator": sim}) as run_id:
            tracking.log_params({"gait": result["gait"], "arm": result["arm"], "seed": result["seed"],
                                 "simulator": sim, "policy_dir": policy_dir,
                                 "output_dir": str(stage.stage_dir(cfg, "evaluation", key)),
                                 "sweep": json.dumps(dataclasses.asdict(cfg.policy_eval.sweep), sort_keys=True),
                                 "episodes": json.dumps(dataclasses.asdict(cfg.policy_eval.episodes), sort_keys=True),
                                 "stability": json.dumps(dataclasses.asdict(cfg.policy_eval.stability), sort_keys=True),
                                 "eval_seconds": result["eval_seconds"]}, run_id)
            tracking.log_metrics(run_id, {k: v for k, v in result["metrics"].items() if v is not None})
            tracking.log_artifact(run_id, work / "metrics.json", "evaluation")
        return {"mlflow_run_id": run_id}

    out, summary, _ = stage.run_stage(cfg, "evaluation", key, build, keep=None)
    result = json.loads((out / "metrics.json").read_text())
    return result | {"dir": str(out), "mlflow_run_id": summary.get("mlflow_run_id")}
