"""Prefect task runners from the ``cluster`` config: where a flow's tasks execute.

* ``local``: :class:`prefect.task_runners.ProcessPoolTaskRunner`, ``n_workers``
  processes on this machine (true parallelism for CPU-bound tasks; Prefect's
  default thread pool shares one interpreter lock).
* ``dask``: :class:`prefect_dask.DaskTaskRunner`, on the scheduler at
  ``address``, or on a ``distributed.LocalCluster`` of ``n_workers`` processes x
  ``threads_per_worker`` threads that lives as long as the flow run.
* ``ray``: :class:`prefect_ray.RayTaskRunner` (the optional ``ray`` extra), on
  the cluster at ``address`` or a local Ray instance.

Use: ``@flow(task_runner=task_runner(cfg.cluster))``, or
``my_flow.with_options(task_runner=task_runner(cfg.cluster))`` for an existing flow.
Task arguments and results cross process boundaries, so they must pickle.
"""

from __future__ import annotations

from typing import Any

from prefect.task_runners import ProcessPoolTaskRunner

from quadgen.errors import QuadgenError
from quadgen.stages.ops_config import ClusterConfig


class RunnerError(QuadgenError):
    """A cluster kind whose integration is missing or misconfigured."""


def task_runner(cluster: ClusterConfig | None = None) -> Any:
    """A fresh Prefect task runner for ``cluster`` (default: the local process pool)."""
    cluster = cluster or ClusterConfig()
    if cluster.kind == "local":
        return ProcessPoolTaskRunner(max_workers=cluster.n_workers)
    if cluster.kind == "dask":
        return _dask_runner(cluster)
    if cluster.kind == "ray":
        return _ray_runner(cluster)
    raise RunnerError(f"cluster.kind '{cluster.kind}': choose local, dask or ray")


def _dask_runner(cluster: ClusterConfig) -> Any:
    try:
        from prefect_dask import DaskTaskRunner
    except ImportError as exc:
        raise RunnerError(f"cluster.kind 'dask' needs prefect-dask ({exc}); "
                          "install the project's pinned dependencies: pip install -e . -c constraints.txt") from None
    if cluster.address:
        return DaskTaskRunner(address=cluster.address)
    return DaskTaskRunner(
        cluster_class="distributed.LocalCluster",
        cluster_kwargs={
            "n_workers": cluster.n_workers,
            "threads_per_worker": cluster.threads_per_worker,
            "processes": True,
            # No fixed dashboard port: two flows at once would fight over :8787.
            "dashboard_address": None,
        },
    )


def _ray_runner(cluster: ClusterConfig) -> Any:
    try:
        from prefect_ray import RayTaskRunner
    except ImportError as exc:
        raise RunnerError(f"cluster.kind 'ray' needs prefect-ray and Ray ({exc}); "
                          "install them with: pip install -e '.[ray]'") from None
    if cluster.address:
        return RayTaskRunner(address=cluster.address)
    # A local Ray instance sized like the Dask cluster would be.
    return RayTaskRunner(init_kwargs={"num_cpus": cluster.n_workers * cluster.threads_per_worker})
