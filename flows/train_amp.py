"""AMP flow: data prep and the generator (cached), the generated clips, then one policy per (gait, arm, seed).

``quadgen run amp --profile smoke``. The policies are independent, so they
fan out over a Prefect task runner: in this process when ``amp.max_workers``
is 1, a local process pool otherwise, or the Dask / Ray cluster of the
``cluster`` config section. Outputs: ``<run_root>/<profile>/amp/<key>/`` per
policy (see :mod:`quadgen.stages.policy`).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from prefect import flow
from prefect.task_runners import ThreadPoolTaskRunner

from flows.data_prep import data_prep_flow
from quadgen.errors import QuadgenError
from quadgen.stages.config import ARMS_FROM_GENERATED, QuadgenConfig, load_config
from quadgen.stages.policy import policy_jobs
from tasks import amp as a
from tasks import generator as g
from tasks import tracking
from tasks.generated import generated_dataset_task, generated_key
from tasks.results import AmpRun
from tasks.runners import task_runner


def policy_task_runner(cfg: QuadgenConfig, workers: int):
    """Where the independent per-policy (or per-evaluation) tasks run."""
    if cfg.cluster.kind != "local":
        return task_runner(cfg.cluster)
    if workers <= 1:
        return ThreadPoolTaskRunner(max_workers=1)
    return task_runner(cfg.cluster.model_copy(update={"n_workers": workers}))


class MissingGaitData(QuadgenError):
    """A gait of ``amp.gaits`` has no training clips in the dataset."""


def check_gaits(cfg: QuadgenConfig, dataset_dir: str) -> None:
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    have = {g for g, row in manifest.get("gaits", {}).items() if row.get("train", {}).get("frames", 0) > 0}
    missing = [g for g in cfg.amp.gaits if g not in have]
    if missing:
        raise MissingGaitData(f"amp.gaits: the dataset {dataset_dir} has no training frames of {', '.join(missing)} "
                              f"(gaits with training data: {', '.join(sorted(have)) or 'none'}); "
                              "set amp.gaits or add data")


def train_amp_flow(cfg: QuadgenConfig | None = None, parent_run_id: str | None = None,
                   generator_dir: str | None = None, dataset_dir: str | None = None) -> AmpRun:
    cfg = cfg or load_config("smoke")
    runner = policy_task_runner(cfg, cfg.amp.max_workers)
    return _amp_flow.with_options(task_runner=runner)(cfg, parent_run_id, generator_dir, dataset_dir)


@flow(name="amp", log_prints=True, validate_parameters=False)
def _amp_flow(cfg: QuadgenConfig, parent_run_id: str | None, generator_dir: str | None,
              dataset_dir: str | None) -> AmpRun:
    with tracking.parent_run(cfg, "amp", parent_run_id) as run_id:
        started = time.time()
        if dataset_dir is None:
            dataset_dir = data_prep_flow(cfg, parent_run_id=run_id).dataset_dir
        jobs = policy_jobs(cfg.amp)
        check_gaits(cfg, dataset_dir)
        generated_dir = None
        if any(j.arm in ARMS_FROM_GENERATED for j in jobs):
            if generator_dir is None:
                key = g.generator_key(cfg, dataset_dir)
                generator_dir = g.train_generator_task(cfg, key, dataset_dir, run_id)
            generated_dir = generated_dataset_task(cfg, generated_key(cfg, generator_dir, dataset_dir),
                                                   generator_dir, dataset_dir, run_id)
        futures = [a.train_policy_task.submit(cfg, a.policy_key(cfg, j, dataset_dir, generated_dir), j,
                                              dataset_dir, generated_dir if j.arm in ARMS_FROM_GENERATED else None, run_id)
                   for j in jobs]
        policies = {j.name: f.result() for j, f in zip(jobs, futures)}
        seconds = round(time.time() - started, 2)
        tracking.log_metrics(run_id, {"amp_flow_seconds": seconds, "policies": len(policies)})
        return AmpRun(dataset_dir=dataset_dir, generator_dir=generator_dir, generated_dir=generated_dir,
                      policies=policies, mlflow_parent_run_id=run_id, seconds=seconds)


if __name__ == "__main__":
    print(train_amp_flow())
