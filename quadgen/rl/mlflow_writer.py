"""An rsl-rl log writer that records training scalars in an MLflow run.

rsl-rl 5.5.1's ``Logger`` builds its writer from ``train_cfg["logger"]`` (a
dict with ``class_name`` plus keyword arguments, resolved like the
algorithm) and calls ``add_scalar(tag, value, step)`` for every metric of an
iteration; any :class:`rsl_rl.utils.LogWriter` subclass fits. This one logs
into an *existing* run (the tracking code owns the run's life), batching the
metrics with ``MlflowClient.log_batch`` (at most 1000 a call, MLflow's
limit); :meth:`flush` sends what is pending (``quadgen.rl.runner`` calls it
after every iteration), :meth:`stop` flushes and leaves the run open.

rsl-rl's tags look like ``Loss/value``, ``Train/mean_reward/time`` or, from an
environment's ``extras["log"]``, ``/reward/tracking``; MLflow refuses names
starting with '/' and characters outside ``[A-Za-z0-9_.- /]`` (colons too on
Windows), so :func:`sanitize_metric_name` maps every tag to a valid name.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import time
from typing import Any

from mlflow.entities import Metric
from mlflow.tracking import MlflowClient
from rsl_rl.utils import LogWriter

MAX_METRICS_PER_BATCH = 1000
MAX_NAME_LENGTH = 250
_BAD_CHARS = re.compile(r"[^A-Za-z0-9_.\- /]")


def sanitize_metric_name(tag: str, prefix: str = "") -> str:
    """A valid MLflow metric name for an rsl-rl tag: invalid characters -> '_', no
    empty, '.' or '..' path parts (so no leading, trailing or doubled '/')."""
    text = _BAD_CHARS.sub("_", f"{prefix}/{tag}" if prefix else str(tag))
    parts = [p.strip() for p in text.split("/")]
    parts = [("_" if p in (".", "..") else p) for p in parts if p]
    name = "/".join(parts) or "_"
    return name[:MAX_NAME_LENGTH].rstrip("/")


class MlflowLogWriter(LogWriter):
    """Scalars of rsl-rl training -> metrics of MLflow run ``run_id``.

    Args:
        log_dir: rsl-rl's log directory (passed by its Logger; unused here).
        run_id: the MLflow run to log into (must exist).
        tracking_uri: MLflow tracking URI (e.g. ``sqlite:///.../mlflow.db``); None: MLflow's default.
        prefix: prepended to every metric name (``rl`` gives ``rl/Loss/value``).
        log_config: store rsl-rl's train config as the artifact ``<prefix>/rsl_rl_train_cfg.json``.
        log_checkpoints: upload every checkpoint rsl-rl saves as an artifact (large; off by default).
    """

    def __init__(self, log_dir: str | None = None, *, run_id: str, tracking_uri: str | None = None,
                 prefix: str = "", log_config: bool = True, log_checkpoints: bool = False, client=None) -> None:
        self.log_dir = log_dir
        self.run_id = run_id
        self.prefix = prefix.strip("/")
        self.log_config = log_config
        self.log_checkpoints = log_checkpoints
        self.client = client if client is not None else MlflowClient(tracking_uri)
        self.client.get_run(run_id)  # fail now, with MLflow's message, if the run does not exist
        self._pending: list = []
        self.metrics_logged = 0

    def add_scalar(self, tag: str, scalar_value: Any, global_step: int) -> None:
        value = float(scalar_value.item() if hasattr(scalar_value, "item") else scalar_value)
        if not math.isfinite(value):  # MLflow stores NaN but not every backend takes inf; keep the trail
            value = float("nan") if math.isnan(value) else math.copysign(1e308, value)
        self._pending.append(Metric(key=sanitize_metric_name(tag, self.prefix), value=value,
                                    timestamp=int(time.time() * 1000), step=int(global_step)))
        if len(self._pending) >= MAX_METRICS_PER_BATCH:
            self.flush()

    def flush(self) -> None:
        while self._pending:
            batch, self._pending = self._pending[:MAX_METRICS_PER_BATCH], self._pending[MAX_METRICS_PER_BATCH:]
            self.client.log_batch(self.run_id, metrics=batch)
            self.metrics_logged += len(batch)

    def store_config(self, env_cfg: dict | object, train_cfg: dict) -> None:
        if not self.log_config:
            return
        # default=str: a class or function given as class_name is recorded by name, not refused
        if dataclasses.is_dataclass(env_cfg) and not isinstance(env_cfg, type):
            env_cfg = dataclasses.asdict(env_cfg)
        doc = json.loads(json.dumps({"train_cfg": train_cfg, "env_cfg": env_cfg}, default=str))
        name = f"{self.prefix}/rsl_rl_train_cfg.json" if self.prefix else "rsl_rl_train_cfg.json"
        self.client.log_dict(self.run_id, doc, name)

    def save_model(self, model_path: str, it: int) -> None:
        if self.log_checkpoints:
            self.client.log_artifact(self.run_id, model_path, f"{self.prefix}/checkpoints" if self.prefix else "checkpoints")

    def stop(self) -> None:
        self.flush()
