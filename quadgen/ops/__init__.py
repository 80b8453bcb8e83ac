"""Operations: local Prefect/MLflow services, scheduled deployments, run comparison, task runners.

Importing this package is cheap: the config models live in
:mod:`quadgen.stages.ops_config`; services, serving, comparison and runners import
Prefect / MLflow / Dask only when used.
"""

from quadgen.stages.ops_config import ClusterConfig, ScheduleConfig, Schedules, ServicesConfig

__all__ = ["ClusterConfig", "ScheduleConfig", "Schedules", "ServicesConfig"]
