"""What the tasks hand back to their flows: small frozen records instead of ``dict[str, Any]``.

A stage's own summary (the ``_SUCCESS`` file of :mod:`tasks.stage`) stays JSON; these are the values a
task returns to the flow that called it. None is cached by Prefect (the cached tasks return paths).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class BenchmarkRun:
    """One method's in-between benchmark on the test windows (:func:`quadgen.metrics.inbetween.evaluate_inbetween`).

    ``rows``: one row per gait and transition length; ``csv`` / ``markdown``: the tables written;
    ``mlflow_run_id``: the run that logged them."""

    rows: list[dict[str, Any]]
    csv: str
    markdown: str
    mlflow_run_id: str
