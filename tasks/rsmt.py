"""Prefect tasks of the RSMT baseline: retrain it on our data and evaluate it like ours.

RSMT gets the training budget of our generator (``rsmt_profile`` copies it
from ``generator_profile``, including the YAML ``generator:`` overrides), the
same dataset and split, and the same in-between benchmark.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from prefect import task

from quadgen.config import QuadgenConfig, build_component
from tasks import stage, tracking

RSMT_CODE = ("baselines", "models", "training", "robots", "utils", "generate.py")


def rsmt_config(cfg: QuadgenConfig):
    from quadgen.baselines.rsmt import rsmt_profile
    from quadgen.config import ConfigError

    try:
        return rsmt_profile(cfg.profile, seed=cfg.seed, overrides=cfg.rsmt, generator_overrides=cfg.generator)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"rsmt: {exc}") from None


def rsmt_key(cfg: QuadgenConfig, dataset_dir: str) -> str:
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    return stage.stage_key(cfg, ("generator", "rsmt", "seed", "profile"), {"dataset": manifest["content_hash"]},
                           stage.code_fingerprint(*RSMT_CODE))


@task(name="train_rsmt", cache_key_fn=stage.prefect_cache_key("rsmt"), persist_result=True,
      retries=1, retry_condition_fn=stage.retry_transient)
def train_rsmt_task(cfg: QuadgenConfig, key: str, dataset_dir: str, parent_run_id: str) -> str:
    from quadgen.baselines.rsmt import train_rsmt
    from quadgen.data.pipeline import load_dataset

    rcfg = rsmt_config(cfg)

    def build(work: Path) -> dict[str, Any]:
        dataset = load_dataset(dataset_dir)
        with tracking.stage_run(cfg, "rsmt", "train_rsmt", parent_run_id) as run_id:
            tracking.log_params(tracking.flatten({"rsmt": rcfg.to_dict()}), run_id)
            tracking.log_params({"dataset.content_hash": dataset.content_hash(), "dataset.dir": dataset_dir,
                                 "output_dir": str(stage.stage_dir(cfg, "rsmt", key))}, run_id)

            def on_metrics(step: int, record: dict[str, float]) -> None:
                tracking.log_metrics(run_id, {k.replace("/", "."): v for k, v in record.items()
                                              if not k.endswith("/step")}, step=step)

            doc = train_rsmt(dataset, rcfg, work, on_metrics=on_metrics)
            tracking.log_artifact(run_id, doc)
            for net in ("pae", "cmoe", "sampler"):
                if (work / net / "model.pt").exists():
                    tracking.log_artifact(run_id, work / net / "model.pt", f"networks/{net}")
        return {"mlflow_run_id": run_id}

    out, _, _ = stage.run_resumable_stage(cfg, "rsmt", key, build)
    return str(out)


@task(name="evaluate_rsmt", retries=1, retry_condition_fn=stage.retry_transient)
def evaluate_rsmt_task(cfg: QuadgenConfig, rsmt_dir: str, dataset_dir: str, parent_run_id: str) -> dict[str, Any]:
    from quadgen.baselines.rsmt import load_rsmt
    from quadgen.data.pipeline import load_dataset
    from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, evaluate_inbetween, write_tables
    from tasks.generator import log_evaluation

    bcfg = build_component(InbetweenBenchmarkConfig, cfg.evaluation.inbetween, "evaluation.inbetween")
    rows = evaluate_inbetween(load_rsmt(rsmt_dir).as_model(), load_dataset(dataset_dir), bcfg)
    out = Path(rsmt_dir) / "evaluation"
    out.mkdir(exist_ok=True)
    csv_path, md_path = write_tables(rows, out, name="inbetween", model_name="RSMT")
    run_id = log_evaluation(cfg, "rsmt", "evaluate_rsmt", parent_run_id, rows, bcfg, rsmt_dir, csv_path, md_path)
    return {"rows": rows, "csv": str(csv_path), "markdown": str(md_path), "mlflow_run_id": run_id}
