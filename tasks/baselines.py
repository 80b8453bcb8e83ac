"""Prefect task scoring the trivial in-between baselines and the ground truth on the benchmark.

Linear interpolation and hold-last-frame (:mod:`quadgen.baselines.interpolation`)
are scored by the same :func:`quadgen.metrics.inbetween.evaluate_inbetween`
and the same test windows as the generator and RSMT, and logged to MLflow
like them (one run each), so every Table I row has a run id.
"""

from __future__ import annotations

from pathlib import Path

from prefect import task

from quadgen.baselines import interpolation
from quadgen.metrics.inbetween import GROUND_TRUTH, InbetweenBenchmarkConfig, evaluate_inbetween, write_tables
from quadgen.stages.config import QuadgenConfig, build_component
from quadgen.stages.data_prep import load_dataset
from quadgen.vocabulary import METHOD_REGISTRY, UNTRAINED_METHODS
from tasks import stage
from tasks.generator import log_evaluation
from tasks.results import BenchmarkRun

#: method -> (callable name in quadgen.baselines.interpolation, or None for the ground truth): every
#: method of the registry that needs no training, in its order
BASELINES = {name: METHOD_REGISTRY[name].interpolation for name in UNTRAINED_METHODS}


@task(name="evaluate_baselines", retries=1, retry_condition_fn=stage.retry_transient)
def evaluate_baselines_task(cfg: QuadgenConfig, dataset_dir: str, parent_run_id: str) -> dict[str, BenchmarkRun]:
    """The benchmark of each method that needs no training (lerp, hold, the ground truth), by name."""
    bcfg = build_component(InbetweenBenchmarkConfig, cfg.evaluation.inbetween, "evaluation.inbetween")
    dataset = load_dataset(dataset_dir)
    out_dir = cfg.run_root() / cfg.profile / "baselines" / Path(dataset_dir).name
    out_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, BenchmarkRun] = {}
    for method, fn in BASELINES.items():
        model = GROUND_TRUTH if fn is None else getattr(interpolation, fn)
        rows = evaluate_inbetween(model, dataset, bcfg)
        csv_path, md_path = write_tables(rows, out_dir, name=method, model_name=method)
        run_id = log_evaluation(cfg, "baselines", f"evaluate_{method}", parent_run_id, rows, bcfg, str(out_dir),
                                csv_path, md_path)
        results[method] = BenchmarkRun(rows=rows, csv=str(csv_path), markdown=str(md_path), mlflow_run_id=run_id)
    return results
