"""The tracked, resumable training stage shared by our generator and the RSMT baseline."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

from quadgen.config import QuadgenConfig
from tasks import stage, tracking


def dataset_stage_key(cfg: QuadgenConfig, sections: tuple[str, ...], dataset_dir: str, code: tuple[str, ...]) -> str:
    """Stage key of a training on a dataset: config sections + the dataset's content hash + code."""
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    return stage.stage_key(cfg, sections, {"dataset": manifest["content_hash"]}, stage.code_fingerprint(*code))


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
    from quadgen.data.pipeline import load_dataset

    def build(work: Path) -> dict[str, Any]:
        dataset = load_dataset(dataset_dir)
        method = {"generator": "ours"}.get(flow, flow)
        with tracking.stage_run(cfg, flow, f"train_{flow}", parent_run_id, tags={"method": method}) as run_id:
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
