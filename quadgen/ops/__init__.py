"""Operator tools above the flows: local Prefect/MLflow services, scheduled deployments, run comparison.

Importing this package is cheap: it re-exports the config models of :mod:`quadgen.stages.ops_config`;
the modules that run Prefect or MLflow import them at their top and are imported by ``quadgen.ops.cli``
when a command needs them. The task runners (local processes, Dask, Ray) are :mod:`tasks.runners`.
"""

from quadgen.stages.ops_config import ClusterConfig, ScheduleConfig, Schedules, ServicesConfig

__all__ = ["ClusterConfig", "ScheduleConfig", "Schedules", "ServicesConfig"]
