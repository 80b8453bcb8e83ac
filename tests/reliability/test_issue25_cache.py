"""Issue 25 item 18: the in-between evaluations are cached, locked stages; a rerun with the same inputs
returns the finished tables and the MLflow run that logged them instead of evaluating again."""

import json

import pytest

pytestmark = pytest.mark.e2e  # a real MLflow store and the benchmark on real data


@pytest.fixture()
def dataset_stage(tmp_path, a1_dataset):
    """A dataset laid out as a data-prep stage (``<stage>/dataset/`` and its manifest)."""
    stage_dir = tmp_path / "dataset-stage"
    a1_dataset.save(stage_dir / "dataset")
    a1_dataset.write_manifest(stage_dir / "manifest.json")
    return stage_dir


def test_baseline_evaluations_are_served_from_the_stage_cache(tmp_path, dataset_stage):
    from mlflow.tracking import MlflowClient

    from quadgen.stages.config import load_config
    from tasks import tracking
    from tasks.baselines import evaluate_baselines_task

    root = tmp_path / "runs"
    cfg = load_config("smoke", overrides=[f"paths.run_root={root}"])
    tracking.configure(cfg)
    with tracking.parent_run(cfg, "table1", None) as parent:
        first = evaluate_baselines_task.fn(cfg, str(dataset_stage), parent)
        stages = sorted((root / "smoke" / "inbetween_evaluation").iterdir())
        mtimes = {p: (p / "_SUCCESS").stat().st_mtime_ns for p in stages if p.is_dir()}
        second = evaluate_baselines_task.fn(cfg, str(dataset_stage), parent)
    assert set(first) == {"lerp", "hold", "ground_truth"}
    for method in first:
        assert second[method].mlflow_run_id == first[method].mlflow_run_id, method
        assert json.dumps(second[method].rows, default=str) == json.dumps(first[method].rows, default=str)
    assert len(mtimes) == 3 and all((p / "_SUCCESS").stat().st_mtime_ns == t for p, t in mtimes.items())
    client = MlflowClient(cfg.tracking_uri())
    exp = client.get_experiment_by_name("quadgen-table1-smoke")
    evaluations = [r for r in client.search_runs([exp.experiment_id], max_results=100)
                   if r.data.tags.get("stage", "").startswith("evaluate_")]
    assert len(evaluations) == 3, [r.info.run_name for r in evaluations]  # logged once, not per call
