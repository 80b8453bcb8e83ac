"""Config sections of the operations commands: ``services``, ``schedules``, ``cluster``.

They follow :mod:`quadgen.stages.config` (unknown keys and wrong types are errors,
values are frozen) and are meant to sit in ``QuadgenConfig`` as::

    services: ServicesConfig = ServicesConfig()
    schedules: Schedules = []
    cluster: ClusterConfig = ClusterConfig()

This module does not import :mod:`quadgen.stages.config` (which imports this one).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

#: Names a schedule may run; :func:`quadgen.ops.serve.flow_by_name` maps them to flow functions.
FLOW_NAMES = ("paper", "generator", "data_prep", "amp", "evaluate", "report", "rsmt")


class _Section(BaseModel):
    # Same model config as quadgen.stages.config.Section.
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class ServicesConfig(_Section):
    """The local Prefect server and MLflow tracking server of ``quadgen services up``."""

    #: Interface both servers listen on; 127.0.0.1 keeps them private to this machine.
    host: str = "127.0.0.1"
    #: Further ``Host`` header names the servers answer (this machine's name or address as other machines
    #: reach it, with ``host: 0.0.0.0``); every other Host is refused, against DNS rebinding.
    allowed_hosts: list[str] = Field(default_factory=list)
    prefect_port: int = Field(default=4200, ge=1, le=65535)
    mlflow_port: int = Field(default=5000, ge=1, le=65535)
    #: MLflow server worker processes (its default of 4 is too many on a small machine).
    mlflow_workers: int = Field(default=1, ge=1)
    #: PID files, logs and the Prefect home (its database). Empty: ``<run_root>/services``.
    state_dir: str = ""
    #: Seconds to wait for a server's health check to pass after starting it.
    startup_timeout_s: float = Field(default=120.0, gt=0)
    #: Seconds to wait for a server to exit after SIGTERM before it is killed.
    stop_timeout_s: float = Field(default=15.0, gt=0)

    @model_validator(mode="after")
    def _distinct_ports(self) -> "ServicesConfig":
        if self.prefect_port == self.mlflow_port:
            raise ValueError(f"prefect_port and mlflow_port are both {self.prefect_port}; they must differ")
        return self

    def resolve_state_dir(self, run_root: Path) -> Path:
        if not self.state_dir:
            return run_root / "services"
        path = Path(self.state_dir).expanduser()
        return (path if path.is_absolute() else Path.cwd() / path).resolve()

    def prefect_url(self) -> str:
        """The Prefect dashboard; the API is under ``/api``."""
        return f"http://{self.host}:{self.prefect_port}"

    def mlflow_url(self) -> str:
        return f"http://{self.host}:{self.mlflow_port}"


class ScheduleConfig(_Section):
    """One scheduled deployment of ``quadgen serve``: a flow, a profile and when to run it."""

    #: Deployment name, unique among the schedules.
    name: str = Field(min_length=1, max_length=100)
    flow: Literal["paper", "generator", "data_prep", "amp", "evaluate", "report", "rsmt"]
    profile: Literal["smoke", "cpu", "paper"] = "smoke"
    #: A cron expression (5 fields, e.g. ``"0 3 * * *"``); exactly one of cron / interval_seconds.
    cron: str | None = None
    interval_seconds: float | None = Field(default=None, gt=0)
    #: ``--set`` style overrides applied to the profile, e.g. ``["data.fps=60"]``.
    overrides: list[str] = Field(default_factory=list)
    enabled: bool = True

    @field_validator("name")
    @classmethod
    def _plain_name(cls, value: str) -> str:
        if "/" in value or value != value.strip():
            raise ValueError(f"'{value}': a schedule name has no '/' and no surrounding spaces")
        return value

    @field_validator("cron")
    @classmethod
    def _cron_fields(cls, value: str | None) -> str | None:
        # Prefect validates the expression itself when the deployment is built; this
        # catches the common slip (a missing or extra field) at load time.
        if value is not None and len(value.split()) not in (5, 6):
            raise ValueError(f"'{value}': a cron expression has 5 fields (minute hour day month weekday)")
        return value

    @field_validator("overrides")
    @classmethod
    def _key_value(cls, value: list[str]) -> list[str]:
        for text in value:
            if "=" not in text or not text.split("=", 1)[0].strip():
                raise ValueError(f"override '{text}': expected KEY=VALUE, e.g. data.fps=60")
        return value

    @model_validator(mode="after")
    def _one_trigger(self) -> "ScheduleConfig":
        if (self.cron is None) == (self.interval_seconds is None):
            raise ValueError(f"schedule '{self.name}': give exactly one of cron or interval_seconds")
        return self


def _unique_names(schedules: list[ScheduleConfig]) -> list[ScheduleConfig]:
    seen: set[str] = set()
    for schedule in schedules:
        if schedule.name in seen:
            raise ValueError(f"schedule name '{schedule.name}' is used twice")
        seen.add(schedule.name)
    return schedules


#: The ``schedules`` field type: a list of :class:`ScheduleConfig` with unique names.
Schedules = Annotated[list[ScheduleConfig], AfterValidator(_unique_names)]


class ClusterConfig(_Section):
    """Where a flow's tasks run (:func:`tasks.runners.task_runner`)."""

    #: ``local``: a process pool on this machine; ``dask``: a Dask cluster; ``ray``: a Ray cluster.
    kind: Literal["local", "dask", "ray"] = "local"
    #: Scheduler address (``tcp://host:8786`` for Dask, ``ray://host:10001`` for Ray).
    #: Empty: start a local cluster of ``n_workers`` for Dask / a local Ray instance.
    address: str = ""
    n_workers: int = Field(default=2, ge=1)
    threads_per_worker: int = Field(default=1, ge=1)

    @model_validator(mode="after")
    def _address_needs_cluster(self) -> "ClusterConfig":
        if self.address and self.kind == "local":
            raise ValueError(f"address '{self.address}' is set but kind is 'local'; set kind to 'dask' or 'ray'")
        return self
