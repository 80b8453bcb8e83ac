"""Prefect task scoring the trivial in-between baselines and the ground truth on the benchmark.

Linear interpolation and hold-last-frame (:mod:`quadgen.baselines.interpolation`)
are scored by the same :func:`quadgen.metrics.inbetween.evaluate_inbetween`
and the same test windows as the generator and RSMT, and logged to MLflow
like them (one run each), so every Table I row has a run id.
"""

from __future__ import annotations

from prefect import task

from quadgen.baselines import interpolation
from quadgen.metrics.inbetween import GROUND_TRUTH, evaluate_inbetween
from quadgen.stages.config import QuadgenConfig
from quadgen.stages.data_prep import load_dataset
from quadgen.vocabulary import METHOD_REGISTRY, UNTRAINED_METHODS
from tasks import stage
from tasks.generator import log_evaluation
from tasks.inbetween_eval import cached_inbetween_evaluation
from tasks.results import BenchmarkRun

#: method -> (callable name in quadgen.baselines.interpolation, or None for the ground truth): every
#: method of the registry that needs no training, in its order
BASELINES = {name: METHOD_REGISTRY[name].interpolation for name in UNTRAINED_METHODS}


@task(name="evaluate_baselines", retries=1, retry_condition_fn=stage.retry_transient)
def evaluate_baselines_task(cfg: QuadgenConfig, dataset_dir: str, parent_run_id: str) -> dict[str, BenchmarkRun]:
    """The benchmark of each method that needs no training (lerp, hold, the ground truth), by name."""
    results: dict[str, BenchmarkRun] = {}
    for method, fn in BASELINES.items():
        model = GROUND_TRUTH if fn is None else getattr(interpolation, fn)
        done = cached_inbetween_evaluation(  # cached and locked like every stage (issue 25)
            cfg, "baselines", f"evaluate_{method}", str(dataset_dir), method, dataset_dir, parent_run_id,
            lambda bcfg, model=model: evaluate_inbetween(model, load_dataset(dataset_dir), bcfg), method, method,
            log_evaluation, code=("quadgen.baselines.interpolation",))
        results[method] = BenchmarkRun(rows=done["rows"], csv=done["csv"], markdown=done["markdown"],
                                       mlflow_run_id=done["mlflow_run_id"])
    return results
