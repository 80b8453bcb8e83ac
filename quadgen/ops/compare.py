"""Side-by-side comparison of recent flow runs in MLflow (``quadgen compare``).

A flow run is a parent run (no ``mlflow.parentRunId`` tag) with one nested run
per stage (``tasks.tracking``). :func:`compare_runs` takes the newest parent
runs, one row each: identity (name, status, start, profile, config hash, git
commit), the parameters whose values differ between them, the parent's
metrics, and each stage's metrics as ``<stage>.<metric>``.
:func:`format_comparison` prints them as columns, one per run.
"""

from __future__ import annotations

import fnmatch
import math
from pathlib import Path
from typing import Any, Sequence

import pandas as pd
from mlflow.tracking import MlflowClient

from quadgen.errors import QuadgenError

PARENT_TAG = "mlflow.parentRunId"
IDENTITY_COLUMNS = ("run_name", "experiment", "status", "start_time", "profile", "config_hash", "git_commit")


class CompareError(QuadgenError):
    """Runs that cannot be compared as asked (no such experiment, bad arguments)."""


def _experiments(client, experiment: str | None, prefix: str) -> list[Any]:
    if experiment:
        for name in (experiment, f"{prefix}-{experiment}"):
            found = client.get_experiment_by_name(name)
            if found is not None:
                return [found]
        # A flow name: its experiments of every profile (``<prefix>-<flow>-<profile>``).
        every = client.search_experiments()
        found = [e for e in every if e.name.startswith(f"{prefix}-{experiment}-")]
        if found:
            return found
        names = sorted(e.name for e in every)
        raise CompareError(f"no experiment '{experiment}' (nor '{prefix}-{experiment}[-<profile>]'); "
                           f"experiments: {', '.join(names) or 'none'}")
    return [e for e in client.search_experiments() if e.name.startswith(f"{prefix}-")]


def _stage_metrics(client, parent) -> dict[str, float]:
    """Metrics of the parent's nested runs, ``<stage>.<metric>``; the newest run of a stage wins."""
    children = client.search_runs(
        [parent.info.experiment_id],
        filter_string=f"tags.`{PARENT_TAG}` = '{parent.info.run_id}'",
        order_by=["attributes.start_time ASC"],
        max_results=1000,
    )
    out: dict[str, float] = {}
    for child in children:  # oldest first, so a rerun of a stage overwrites the earlier one
        stage = child.data.tags.get("quadgen.stage") or child.info.run_name or child.info.run_id[:8]
        for key, value in child.data.metrics.items():
            out[f"{stage}.{key}"] = value
    return out


def _wanted(key: str, patterns: Sequence[str] | None) -> bool:
    return not patterns or any(fnmatch.fnmatchcase(key, p) or key.endswith(f".{p}") for p in patterns)


def compare_runs(
    tracking_uri: str,
    experiment: str | None = None,
    max_runs: int = 5,
    metrics: Sequence[str] | None = None,
    prefix: str = "quadgen",
) -> pd.DataFrame:
    """The newest ``max_runs`` parent runs, one row each (index: run id), newest first.

    ``experiment``: an experiment name, or a flow name (its ``<prefix>-<flow>-<profile>``
    experiments); default every ``<prefix>-*`` experiment. ``metrics``: metric names or
    glob patterns to keep (``loss``, ``train_*``, ``pae.*``); a bare name also
    matches that metric of every stage. Columns: :data:`IDENTITY_COLUMNS`, then
    ``param.<key>`` for the parameters that differ, then the metrics.
    """
    if max_runs < 1:
        raise CompareError(f"max_runs {max_runs}: must be at least 1")
    if tracking_uri.startswith("sqlite:///"):
        store = Path(tracking_uri.removeprefix("sqlite:///"))
        if not store.exists():  # MLflow would create an empty store; say there is nothing yet
            raise CompareError(f"no MLflow store at {store}: run a flow first, or set tracking.tracking_uri")
    client = MlflowClient(tracking_uri=tracking_uri)
    experiments = _experiments(client, experiment, prefix)
    if not experiments:
        return pd.DataFrame(columns=list(IDENTITY_COLUMNS))
    names = {e.experiment_id: e.name for e in experiments}
    parents = client.search_runs(
        list(names),
        filter_string=f"tags.`{PARENT_TAG}` IS NULL",
        order_by=["attributes.start_time DESC"],
        max_results=max_runs,
    )
    if not parents:
        return pd.DataFrame(columns=list(IDENTITY_COLUMNS))
    rows: dict[str, dict[str, Any]] = {}
    params: dict[str, dict[str, str]] = {}
    for run in parents:
        tags = run.data.tags
        row: dict[str, Any] = {
            "run_name": run.info.run_name,
            "experiment": names[run.info.experiment_id],
            "status": run.info.status,
            "start_time": pd.Timestamp(run.info.start_time, unit="ms", tz="UTC"),
            "profile": tags.get("quadgen.profile", ""),
            "config_hash": tags.get("quadgen.config_hash", ""),
            "git_commit": tags.get("quadgen.git_commit", ""),
        }
        run_metrics = dict(run.data.metrics) | _stage_metrics(client, run)
        row["_metrics"] = {k: v for k, v in run_metrics.items() if _wanted(k, metrics)}
        rows[run.info.run_id] = row
        params[run.info.run_id] = dict(run.data.params)

    differing = _differing_params(params)
    metric_keys = sorted({k for row in rows.values() for k in row["_metrics"]})
    records = []
    for run_id, row in rows.items():
        run_metrics = row.pop("_metrics")
        record = row | {f"param.{k}": params[run_id].get(k) for k in differing}
        record |= {k: run_metrics.get(k, math.nan) for k in metric_keys}
        records.append(record)
    return pd.DataFrame.from_records(records, index=pd.Index(list(rows), name="run_id"))


def _differing_params(params: dict[str, dict[str, str]]) -> list[str]:
    """Parameter keys whose value is not the same in every run (a missing value counts as different)."""
    if len(params) < 2:
        return []
    keys = sorted({k for p in params.values() for k in p})
    return [k for k in keys if len({p.get(k) for p in params.values()}) > 1]


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, pd.Timestamp):
        return value.strftime("%Y-%m-%d %H:%M:%S")
    text = str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def format_comparison(df: pd.DataFrame) -> str:
    """The comparison as text: one column per run (newest left), one line per field."""
    if df.empty:
        return "no runs to compare"
    shown = df.astype(object)
    if "git_commit" in shown.columns:
        shown["git_commit"] = shown["git_commit"].map(_short_commit)
    table = shown.T.map(_cell)
    table.columns = [str(run_id)[:8] for run_id in df.index]
    return table.to_string()


def _short_commit(commit: Any) -> str:
    text = str(commit or "-")
    base, dirty, _ = text.partition("-dirty")
    return base[:10] + ("-dirty" if dirty else "")
