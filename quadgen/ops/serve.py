"""Scheduled deployments: the config's ``schedules`` served by a Prefect runner (``quadgen serve``).

Every schedule becomes a deployment ``quadgen-scheduled/<name>`` of one thin
wrapper flow, :func:`scheduled_run`, whose parameters are plain JSON (the flow
name, the profile and ``--set`` overrides). Each run loads and validates the
config itself and calls the registered flow, so a scheduled run is the same
as ``quadgen run <flow> --profile P --set ...`` typed at that moment.

Schedules need a Prefect server (``quadgen services up``); a flow run outside a
server only gets a temporary one that forgets deployments when it exits.
"""

from __future__ import annotations

import asyncio
import dataclasses
import datetime
import importlib
import os
from typing import Any, Callable, Sequence

from prefect import flow
from prefect.runner import Runner
from prefect.settings import PREFECT_API_URL, temporary_settings

from quadgen.errors import QuadgenError
from quadgen.ops.services import is_healthy
from quadgen.stages.config import load_config
from quadgen.stages.ops_config import FLOW_NAMES, ScheduleConfig, ServicesConfig

#: Wrapper flow name; deployments are ``<WRAPPER_FLOW>/<schedule name>``.
WRAPPER_FLOW = "quadgen-scheduled"

#: Schedule flow name -> ``module:function`` of the flow taking a ``QuadgenConfig``.
FLOW_TARGETS: dict[str, str] = {
    "data_prep": "flows.data_prep:data_prep_flow",
    "generator": "flows.train_generator:train_generator_flow",
    "rsmt": "flows.train_rsmt:train_rsmt_flow",
    "amp": "flows.train_amp:train_amp_flow",
    "evaluate": "flows.evaluate:evaluate_flow",
    "report": "flows.report:report_flow",
    "paper": "flows.paper:paper_flow",
}
#: ``name=module:function[,name=module:function...]``: points schedule names at other flows.
#: Read in the flow-run process too, so the runner's environment carries it there.
FLOWS_ENV = "QUADGEN_FLOWS"


class ServeError(QuadgenError):
    """Schedules that cannot be served as configured."""


def _targets() -> dict[str, str]:
    targets = dict(FLOW_TARGETS)
    extra = os.environ.get(FLOWS_ENV, "").strip()
    for item in filter(None, (part.strip() for part in extra.split(","))):
        name, sep, target = item.partition("=")
        if not sep or ":" not in target:
            raise ServeError(f"${FLOWS_ENV}: '{item}': expected NAME=module:function")
        targets[name.strip()] = target.strip()
    return targets


def flow_by_name(name: str) -> Callable[..., Any]:
    """The flow function that schedules call ``name``; it takes the loaded ``QuadgenConfig``."""
    if name not in FLOW_NAMES:
        raise ServeError(f"unknown flow '{name}': choose one of {', '.join(FLOW_NAMES)}")
    targets = _targets()
    if name not in targets:
        raise ServeError(f"flow '{name}' has no implementation to schedule yet "
                         f"(available: {', '.join(sorted(targets))})")
    module_name, _, attr = targets[name].partition(":")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ServeError(f"flow '{name}': cannot load {targets[name]}: {exc}") from None


@flow(name=WRAPPER_FLOW, log_prints=True)
def scheduled_run(flow: str, profile: str = "smoke", overrides: list[str] | None = None) -> dict[str, Any]:
    """Load ``profile`` with ``overrides`` and run the registered flow ``flow`` on it."""
    cfg = load_config(profile, overrides=list(overrides or []))
    result = flow_by_name(flow)(cfg)
    print(f"scheduled {flow} ({profile}) finished")
    return _json_safe(result)


def _json_safe(value: Any) -> Any:
    # Flow results (tasks.results records) hold paths and numbers; anything else is shown as text.
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _json_safe(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    return str(value)


def build_deployments(schedules: Sequence[ScheduleConfig]) -> list[Any]:
    """One ``RunnerDeployment`` of :func:`scheduled_run` per enabled schedule."""
    deployments = []
    for schedule in schedules:
        if not schedule.enabled:
            continue
        flow_by_name(schedule.flow)  # fail now, not at 3 a.m.
        when: dict[str, Any] = (
            {"cron": schedule.cron} if schedule.cron is not None
            else {"interval": datetime.timedelta(seconds=schedule.interval_seconds)}
        )
        try:
            deployments.append(scheduled_run.to_deployment(
                name=schedule.name,
                parameters={"flow": schedule.flow, "profile": schedule.profile,
                            "overrides": list(schedule.overrides)},
                tags=["quadgen", f"flow:{schedule.flow}", f"profile:{schedule.profile}"],
                description=f"quadgen {schedule.flow} --profile {schedule.profile}",
                **when,
            ))
        except ValueError as exc:  # Prefect's own check of the cron expression
            raise ServeError(f"schedule '{schedule.name}': {exc}") from None
    return deployments


def prefect_api_url(cfg, services: ServicesConfig | None = None) -> str:
    """$PREFECT_API_URL when set, else the API of the configured local server."""
    env = os.environ.get("PREFECT_API_URL", "").strip()
    if env:
        return env.rstrip("/")
    svc = services or getattr(cfg, "services", None) or ServicesConfig()
    return f"{svc.prefect_url()}/api"


def serve_deployments(
    cfg,
    schedules: Sequence[ScheduleConfig] | None = None,
    limit: int | None = None,
    once: bool = False,
    services: ServicesConfig | None = None,
) -> list[str]:
    """Register the schedules as deployments and run their flow runs until interrupted.

    ``schedules``: default ``cfg.schedules``. ``limit``: most flow runs at once.
    ``once``: one poll of the server, run what is due, wait for it, return.
    Returns the deployment names served.
    """
    schedules = list(schedules if schedules is not None else getattr(cfg, "schedules", []))
    if limit is not None and limit < 1:
        raise ServeError(f"limit {limit}: must be at least 1")
    deployments = build_deployments(schedules)
    if not deployments:
        raise ServeError("no enabled schedules to serve: add entries under 'schedules:' in the profile")
    api = prefect_api_url(cfg, services)
    if not is_healthy(f"{api}/health"):
        raise ServeError(f"no Prefect server answers at {api}; start one with `quadgen services up` "
                         "or point PREFECT_API_URL at yours")

    previous = os.environ.get("PREFECT_API_URL")
    # The env var (not only an in-process setting) so the runner's flow-run subprocesses see it.
    os.environ["PREFECT_API_URL"] = api
    try:
        with temporary_settings(updates={PREFECT_API_URL: api}):
            runner = Runner(name="quadgen-serve", pause_on_shutdown=not once, limit=limit)
            for deployment in deployments:
                runner.add_deployment(deployment)
            names = [f"{WRAPPER_FLOW}/{d.name}" for d in deployments]
            print(f"serving {', '.join(names)} on {api.removesuffix('/api')}", flush=True)
            try:
                asyncio.run(runner.start(run_once=once))
            except KeyboardInterrupt:
                pass
    finally:
        if previous is None:
            os.environ.pop("PREFECT_API_URL", None)
        else:
            os.environ["PREFECT_API_URL"] = previous
    return names
