"""Prefect task: the generator's in-between clips that make the AMP ``generated`` arm.

Cached on (the ``amp`` generation settings, the generator's spec file, the
dataset's content hash, code). Output: ``<run_root>/<profile>/generated/<key>/``
with ``<gait>/<gait>_<i>.json`` (AMP JSON) and ``manifest.json``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from prefect import task

from quadgen.stages.config import QuadgenConfig
from quadgen.stages.data_prep import load_dataset
from quadgen.stages.generate import generate_dataset
from tasks import stage, tracking

#: Entry module of the generated-clips stage (its import closure is the code in the key).
GENERATED_CODE = ("quadgen.stages.generate",)


def generated_key(cfg: QuadgenConfig, generator_dir: str, dataset_dir: str) -> str:
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    spec = hashlib.sha256((Path(generator_dir) / "generator.json").read_bytes()).hexdigest()[:16]
    settings = {"per_gait": cfg.amp.generated_per_gait, "frames": list(cfg.amp.generated_frames),
                "gaits": list(cfg.amp.gaits), "seed": cfg.seed}
    return stage.stage_key(cfg, ("profile",), {"dataset": manifest["content_hash"], "generator": spec,
                                     "settings": json.dumps(settings, sort_keys=True)},
                           stage.code_fingerprint(*GENERATED_CODE))


@task(name="generate_amp_clips", cache_key_fn=stage.prefect_cache_key("generated"), persist_result=True,
      retries=1, retry_condition_fn=stage.retry_transient)
def generated_dataset_task(cfg: QuadgenConfig, key: str, generator_dir: str, dataset_dir: str,
                           parent_run_id: str) -> str:
    def build(work: Path) -> dict[str, Any]:
        dataset = load_dataset(dataset_dir)
        with tracking.stage_run(cfg, "paper", "generate_amp_clips", parent_run_id) as run_id:
            tracking.log_params({"generator_dir": generator_dir, "dataset_dir": dataset_dir,
                                 "per_gait": cfg.amp.generated_per_gait,
                                 "frames": list(cfg.amp.generated_frames), "output_dir":
                                 str(stage.stage_dir(cfg, "generated", key))}, run_id)
            # generate_dataset replaces its output directory atomically; write inside the stage's temp dir.
            manifest_path = generate_dataset(generator_dir, dataset, cfg.amp.generated_per_gait, work / "clips",
                                             n_frames=tuple(cfg.amp.generated_frames), gaits=cfg.amp.gaits,
                                             splits=("train",), seed=cfg.seed)
            manifest = json.loads(Path(manifest_path).read_text())
            metrics = {}
            for gait, row in manifest["gaits"].items():
                metrics[f"{gait}.clips"] = row["clips"]
                metrics[f"{gait}.frames"] = row["frames"]
                if "joint_limit_violation_rate" in row:
                    metrics[f"{gait}.joint_limit_violation_rate"] = row["joint_limit_violation_rate"]
                if row.get("feasibility"):  # how many generated clips pass the data's feasibility gate
                    metrics[f"{gait}.feasibility.passed"] = row["feasibility"]["passed"]
                    metrics[f"{gait}.feasibility.clips"] = row["feasibility"]["clips"]
            tracking.log_metrics(run_id, metrics)
            tracking.log_artifact(run_id, manifest_path, "generated")
        return {"mlflow_run_id": run_id, "clips": manifest["totals"]["clips"]}

    out, _, _ = stage.run_stage(cfg, "generated", key, build)
    return str(out / "clips")
