"""MLflow conventions shared by every task.

* one experiment per flow and profile, named ``<prefix>-<flow>-<profile>``,
  holding the whole tree of a flow run: its parent run and every nested run
  (a sub-flow's stages sit in the caller's experiment, ``mlflow.parentRunId``
  set), so the MLflow UI shows the tree under one experiment;
* every run tagged with ``profile``, ``commit``, ``stage``, ``seed`` and, where
  a stage has them, ``gait``, ``arm``, ``simulator``, ``method``, so the runs
  table can group by them (plus the ``quadgen.*`` bookkeeping tags and the
  Prefect flow-run id);
* metric names grouped by ``/`` (``pae/loss``, ``eval/<gait>.len<L>.<metric>``),
  which the MLflow UI turns into chart sections;
* experiments tagged ``mlflow.experimentKind = custom_model_development``, so
  MLflow 3 opens them in its model-training view (runs, charts), not the GenAI
  one; :func:`experiment_url` builds the link;
* the embedded default store is SQLite under the run root, artifacts beside it,
  so nothing needs a server (``mlflow ui --backend-store-uri <uri>`` shows it).

Runs are started with an explicit ``parent_run_id`` rather than MLflow's
thread-local active-run stack, because Prefect runs tasks in worker threads.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator

import mlflow
import pandas as pd
from mlflow.entities import Metric, Param
from mlflow.tracking import MlflowClient
from prefect.runtime import flow_run as prefect_flow_run

from quadgen.stages.config import REPO_ROOT, QuadgenConfig
from quadgen.utils.interrupt import request_stop
from quadgen.utils.machine import machine_fingerprint, machine_summary


def configure(cfg: QuadgenConfig) -> str:
    cfg.run_root().mkdir(parents=True, exist_ok=True)
    uri = cfg.tracking_uri()
    mlflow.set_tracking_uri(uri)
    return uri


#: The experiment tag MLflow 3's UI reads to pick its view; this value selects the model-training one.
EXPERIMENT_KIND_TAG = "mlflow.experimentKind"
EXPERIMENT_KIND = "custom_model_development"


def experiment_name(cfg: QuadgenConfig, flow: str) -> str:
    return f"{cfg.tracking.experiment_prefix}-{flow}-{cfg.profile}"


def experiment_id(cfg: QuadgenConfig, flow: str) -> str:
    configure(cfg)
    name = experiment_name(cfg, flow)
    client = MlflowClient()
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    artifacts = cfg.run_root() / "mlartifacts" / name
    try:
        return client.create_experiment(name, artifact_location=artifacts.as_uri(),
                                        tags={EXPERIMENT_KIND_TAG: EXPERIMENT_KIND})
    except mlflow.exceptions.MlflowException:
        # Another process created it between our lookup and create.
        return client.get_experiment_by_name(name).experiment_id


def experiment_url(ui_url: str, experiment: str, run_id: str | None = None) -> str:
    """The MLflow UI link of an experiment's runs table (or of one run) in the model-training view.

    MLflow 3's UI opens an experiment in its GenAI view unless the URL's
    ``workflowType`` says otherwise (or the experiment's kind tag does).
    """
    base = ui_url.rstrip("/")
    page = f"runs/{run_id}" if run_id else "runs"
    return f"{base}/#/experiments/{experiment}/{page}?workflowType=machine_learning"


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10
        )
        commit = out.stdout.strip() or "unknown"
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=REPO_ROOT, capture_output=True, text=True, timeout=10,
        ).stdout.strip()
        return commit + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


MACHINE_TAG = "quadgen.machine."


def machine_line(tags: dict[str, str] | None = None) -> str:
    """The one-line machine summary of a run's ``quadgen.machine.*`` tags, or of this process (``tags`` None)."""
    if tags is None:
        return machine_summary(machine_fingerprint())
    fingerprint = {k[len(MACHINE_TAG):]: v for k, v in tags.items() if k.startswith(MACHINE_TAG)}
    return machine_summary(fingerprint) if fingerprint else "not recorded (trained before machine provenance)"


def prefect_flow_run_id() -> str:
    try:
        return str(prefect_flow_run.id or "")
    except Exception:  # outside a flow run
        return ""


def base_tags(cfg: QuadgenConfig, flow: str) -> dict[str, str]:
    commit = git_commit()
    return {
        # Short names for the runs table's group-by and columns.
        "flow": flow,
        "profile": cfg.profile,
        "seed": str(cfg.seed),
        "commit": commit[:12] + ("-dirty" if commit.endswith("-dirty") else ""),
        "quadgen.host": socket.gethostname(),
        "quadgen.pid": str(os.getpid()),
        "quadgen.flow": flow,
        "quadgen.profile": cfg.profile,
        "quadgen.config_hash": cfg.section_hash(),
        "quadgen.git_commit": commit,
        "prefect.flow_run_id": prefect_flow_run_id(),
        # what the floats depend on besides code, config and seed (a rerun elsewhere is read against these)
        **{f"{MACHINE_TAG}{k}": v for k, v in machine_fingerprint().items()},
    }


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def reap_orphan_runs(cfg: QuadgenConfig) -> list[str]:
    """End as KILLED every RUNNING quadgen run whose process on this host is gone.

    A SIGKILL leaves no chance to close a run; the next flow on the store
    closes it. Runs of live processes (a second flow at the same time) and of
    other hosts are left alone.
    """
    configure(cfg)
    client = MlflowClient()
    prefix = f"{cfg.tracking.experiment_prefix}-"
    exps = [e.experiment_id for e in client.search_experiments() if e.name.startswith(prefix)]
    if not exps:
        return []
    host = socket.gethostname()
    reaped = []
    for run in client.search_runs(exps, filter_string="attributes.status = 'RUNNING'", max_results=1000):
        tags = run.data.tags
        pid = tags.get("quadgen.pid", "")
        if tags.get("quadgen.host") != host or not pid.isdigit() or int(pid) == os.getpid():
            continue
        if not _pid_alive(int(pid)):
            client.set_tag(run.info.run_id, "quadgen.end_reason", "process gone (killed)")
            client.set_terminated(run.info.run_id, status="KILLED")
            reaped.append(run.info.run_id)
    return reaped


def previous_stage_seconds(cfg: QuadgenConfig, flow: str) -> dict[str, float]:
    """``{stage: seconds}`` of the newest FINISHED run of this flow and profile (its ``seconds.<stage>``
    metrics), for a flow's ETA; empty when there is none."""
    configure(cfg)
    client = MlflowClient()
    exp = client.get_experiment_by_name(experiment_name(cfg, flow))
    if exp is None:
        return {}
    runs = client.search_runs([exp.experiment_id],
                              filter_string="attributes.status = 'FINISHED' and tags.`mlflow.parentRunId` IS NULL",
                              order_by=["attributes.start_time DESC"], max_results=1)
    if not runs:
        return {}
    return {k.removeprefix("seconds."): v for k, v in runs[0].data.metrics.items() if k.startswith("seconds.")}


@contextlib.contextmanager
def flow_run(cfg: QuadgenConfig, flow: str, run_name: str | None = None) -> Iterator[mlflow.ActiveRun]:
    """The parent run of a flow run. Ends FAILED if the body raises (SIGTERM included, see
    :func:`quadgen.cli.main`); runs of killed processes are closed as KILLED first."""
    reap_orphan_runs(cfg)
    exp = experiment_id(cfg, flow)
    with mlflow.start_run(experiment_id=exp, run_name=run_name or f"{flow}-{cfg.profile}",
                          tags=base_tags(cfg, flow) | {"stage": flow}) as run:
        log_params(flatten(cfg.model_dump(mode="json")))
        yield run


@contextlib.contextmanager
def parent_run(cfg: QuadgenConfig, flow: str, parent_run_id: str | None) -> Iterator[str]:
    """The run id to nest a flow's stages under: the caller's, or a new parent run of this flow.

    A signal that ends the flow (SIGTERM reaches the main thread as Prefect's
    TerminationSignal or our SystemExit, Ctrl-C as KeyboardInterrupt) also asks
    the tasks still running in worker threads to stop (:mod:`quadgen.utils.interrupt`).
    """
    try:
        if parent_run_id:
            yield parent_run_id
            return
        with flow_run(cfg, flow) as run:
            yield run.info.run_id
    except Exception:
        raise
    except BaseException as exc:
        request_stop(f"{flow} flow interrupted ({type(exc).__name__})")
        raise


@functools.lru_cache(maxsize=256)
def _run_experiment(uri: str, run_id: str) -> str:
    return MlflowClient(uri).get_run(run_id).info.experiment_id


@contextlib.contextmanager
def stage_run(cfg: QuadgenConfig, flow: str, stage: str, parent_run_id: str | None,
              tags: dict[str, Any] | None = None) -> Iterator[str]:
    """A nested run for one stage; yields its run id. Safe to use from worker threads.

    With a parent the run goes into the parent's experiment (the tree stays in
    one place); ``tags`` (``gait``, ``arm``, ``seed``, ...) are added to the base tags.
    """
    uri = configure(cfg)
    client = MlflowClient()
    exp = _run_experiment(uri, parent_run_id) if parent_run_id else experiment_id(cfg, flow)
    # `stage` groups the runs of one kind (train_policy-trotting-mocap-s0 -> train_policy).
    tags = base_tags(cfg, flow) | {"quadgen.stage": stage, "stage": stage.split("-")[0]} | {
        k: str(v) for k, v in (tags or {}).items()}
    if parent_run_id:
        tags["mlflow.parentRunId"] = parent_run_id
    run = client.create_run(exp, tags=tags, run_name=stage)
    run_id = run.info.run_id
    try:
        yield run_id
    except BaseException:
        client.set_terminated(run_id, status="FAILED")
        raise
    client.set_terminated(run_id, status="FINISHED")


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in d.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def log_params(params: dict[str, Any], run_id: str | None = None) -> None:
    """Log params in batches; values are stringified and cut to MLflow's 6000-char limit."""
    items = [Param(k, json.dumps(v) if not isinstance(v, str) else v) for k, v in params.items()]
    items = [Param(p.key, p.value[:6000]) for p in items]
    client = MlflowClient()
    rid = run_id or mlflow.active_run().info.run_id
    for i in range(0, len(items), 100):
        client.log_batch(rid, params=items[i : i + 100])


def log_metrics(run_id: str, metrics: dict[str, float], step: int | None = None) -> None:
    now = int(time.time() * 1000)
    items = [Metric(_metric_key(k), float(v), now, step or 0) for k, v in metrics.items()]
    client = MlflowClient()
    for i in range(0, len(items), 500):
        client.log_batch(run_id, metrics=items[i : i + 500])


def _metric_key(key: str) -> str:
    # MLflow rejects names starting with '/' and some characters; keep them readable.
    key = key.lstrip("/")
    return "".join(c if (c.isalnum() or c in "_-./ ") else "_" for c in key)


def log_table(run_id: str, rows: list[dict[str, Any]], artifact_file: str) -> None:
    MlflowClient().log_table(run_id, data=pd.DataFrame(rows), artifact_file=artifact_file)


def log_dict(run_id: str, obj: Any, artifact_file: str) -> None:
    MlflowClient().log_dict(run_id, obj, artifact_file)


def log_artifact(run_id: str, path: str | Path, artifact_path: str | None = None) -> None:
    path = Path(path)
    client = MlflowClient()
    if path.is_dir():
        client.log_artifacts(run_id, str(path), artifact_path)
    else:
        client.log_artifact(run_id, str(path), artifact_path)


def log_text(run_id: str, text: str, artifact_file: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / Path(artifact_file).name
        target.write_text(text)
        parent = str(Path(artifact_file).parent)
        MlflowClient().log_artifact(run_id, str(target), None if parent == "." else parent)
