"""Prefect tasks of the generator flow: train the four networks, evaluate, log to MLflow.

Training is cached on (dataset content hash, generator config, code) and
resumable: it works in ``<key>.partial/`` so a killed run continues from its
checkpoints. Its MLflow run receives per-step losses as they happen, the
checkpoints, and the final models (an MLflow model from code with the state
dicts as artifacts, and a signature: no pickle); a
cached rerun points at that run instead of logging the models again.
"""

from __future__ import annotations

import functools
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import mlflow
import torch
from prefect import task

from quadgen.metrics.inbetween import evaluate_inbetween, table_rows
from quadgen.models.export import InbetweenExport
from quadgen.stages.config import QuadgenConfig, generator_config
from quadgen.stages.data_prep import load_dataset
from quadgen.stages.generate import clip_state, load_generator
from quadgen.training.generator import train_generator
from tasks import stage, tracking, training
from tasks.inbetween_eval import cached_inbetween_evaluation
from tasks.results import BenchmarkRun

#: Entry modules of the generator stage: the training, and the export logged with it.
GENERATOR_CODE = ("quadgen.training.generator", "quadgen.stages.generate", "quadgen.models.export")
#: The MLflow models-from-code files (loading them runs their code; nothing is unpickled).
MODEL_CODE = Path(__file__).resolve().parent / "mlflow_code"


def generator_key(cfg: QuadgenConfig, dataset_dir: str) -> str:
    return training.dataset_stage_key(cfg, ("generator", "seed", "profile"), dataset_dir, GENERATOR_CODE)


@task(name="train_generator", cache_key_fn=stage.prefect_cache_key("generator"), persist_result=True,
      retries=1, retry_condition_fn=stage.retry_transient)
def train_generator_task(cfg: QuadgenConfig, key: str, dataset_dir: str, parent_run_id: str) -> str:
    gcfg = generator_config(cfg)
    return training.tracked_training(
        cfg, "generator", key, dataset_dir, parent_run_id, {"generator": gcfg.to_dict()},
        train=lambda dataset, work, on_metrics: train_generator(dataset, gcfg, work, on_metrics=on_metrics),
        log_outputs=lambda run_id, work, dataset: log_generator_models(cfg, run_id, work, dataset),
    )


def log_generator_models(cfg: QuadgenConfig, run_id: str, generator_dir: Path, dataset) -> None:
    """Checkpoints as artifacts; the whole generator as an MLflow model with a signature, logged as code
    plus state dicts (``mlflow_code/generator_model.py``), so loading it unpickles nothing."""
    tracking.log_artifact(run_id, generator_dir / "generator.json")
    for net in ("pae", "cmoe", "sampler", "phase_predictor"):
        if (generator_dir / net / "model.pt").exists():
            tracking.log_artifact(run_id, generator_dir / net / "model.pt", f"networks/{net}")
    generator = load_generator(generator_dir)
    export = InbetweenExport(generator, n_frames=cfg.evaluation.export_frames)
    # A real input example: the first and a later frame of a dataset segment, first gait.
    clip = dataset.segments[0].clip
    start = clip_state(clip, 0).unsqueeze(0).float()
    target = clip_state(clip, min(cfg.evaluation.export_frames, clip.num_frames - 1)).unsqueeze(0).float()
    example = export.pack(start, target, [generator.gaits[0]]).numpy()
    with torch.no_grad():
        signature = mlflow.models.infer_signature(example, export(torch.as_tensor(example)).numpy())
    with tempfile.TemporaryDirectory() as tmp, mlflow.start_run(run_id=run_id, nested=mlflow.active_run() is not None):
        # Only what load_generator reads: the run document and each network's final state dict.
        weights = Path(tmp) / "generator"
        weights.mkdir()
        shutil.copyfile(generator_dir / "generator.json", weights / "generator.json")
        for net in ("pae", "cmoe", "sampler", "phase_predictor"):
            (weights / net).mkdir()
            shutil.copyfile(generator_dir / net / "model.pt", weights / net / "model.pt")
        mlflow.pyfunc.log_model(
            name="generator", python_model=str(MODEL_CODE / "generator_model.py"),
            artifacts={"generator": str(weights)}, model_config={"n_frames": cfg.evaluation.export_frames},
            signature=signature, input_example=example,
            registered_model_name=f"{cfg.tracking.experiment_prefix}-generator-{cfg.profile}"
            if cfg.tracking.register_models else None)


@task(name="evaluate_generator", retries=1, retry_condition_fn=stage.retry_transient)
def evaluate_generator_task(cfg: QuadgenConfig, generator_dir: str, dataset_dir: str, parent_run_id: str,
                            phase_source: str = "auto", method: str = "ours") -> BenchmarkRun:
    """``phase_source``: the generator's first-phase source (``auto``: the PAE on the context frames;
    ``predictor``: the first-frame phase predictor, Table I's ``ours_predictor`` arm); ``method``: the
    Table I method the run is tagged with (``ours`` or one of its arms)."""
    foot_lock = cfg.inference.foot_lock
    variant = ("_foot_lock" if foot_lock.enabled else "") + ("" if phase_source == "auto" else f"_{phase_source}")
    done = cached_inbetween_evaluation(  # cached and locked like every stage (issue 25)
        cfg, "generator", "evaluate_generator", generator_dir, Path(generator_dir).name, dataset_dir, parent_run_id,
        lambda bcfg: evaluate_inbetween(load_generator(generator_dir).as_model(phase_source=phase_source,
                                                                               foot_lock=foot_lock),
                                        load_dataset(dataset_dir), bcfg),
        f"inbetween{variant}", f"ours{variant}", functools.partial(log_evaluation, method=method),
        extra_params={"inference.foot_lock": json.dumps(foot_lock.to_dict()), "phase_source": phase_source},
        code=("quadgen.training.trained_generator",))
    return BenchmarkRun(rows=done["rows"], csv=done["csv"], markdown=done["markdown"],
                        mlflow_run_id=done["mlflow_run_id"])


#: Table I's method name of each evaluation stage (the baselines' stages are ``evaluate_<method>``).
METHOD_OF_STAGE = {"evaluate_generator": "ours", "evaluate_rsmt": "rsmt"}


def log_evaluation(cfg: QuadgenConfig, flow: str, stage_name: str, parent_run_id: str, rows: list[dict[str, Any]],
                   bcfg: Any, model_dir: str, csv_path: Path, md_path: Path,
                   extra_params: dict[str, str] | None = None, method: str | None = None) -> str:
    """One MLflow run per evaluation: metrics ``eval/<gait>.len<L>.<metric>``, the table, the files.
    ``method``: the ``method`` tag (None: the stage's, :data:`METHOD_OF_STAGE`)."""
    method = method or METHOD_OF_STAGE.get(stage_name, stage_name.removeprefix("evaluate_"))
    with tracking.stage_run(cfg, flow, stage_name, parent_run_id, tags={"method": method}) as run_id:
        tracking.log_params({"model.dir": model_dir, "benchmark": json.dumps(bcfg.__dict__, default=str),
                             **(extra_params or {})}, run_id)
        tracking.log_metrics(run_id, evaluation_metrics(rows))
        tracking.log_table(run_id, table_rows(rows), "tables/inbetween.json")  # scalars only, no per-window lists
        tracking.log_artifact(run_id, csv_path, "tables")
        tracking.log_artifact(run_id, md_path, "tables")
    return run_id


def evaluation_metrics(rows: list[dict[str, Any]]) -> dict[str, float]:
    out = {}
    for r in rows:
        for k, v in r.items():
            if isinstance(v, float) and k not in ("length", "context_frames") and v == v:  # NaN: no test window
                out[f"eval/{r['gait']}.len{r['length']}.{k}"] = v
    return out
