"""The in-between benchmark of one method as a cached stage (ours, RSMT, the untrained baselines).

``<run_root>/<profile>/inbetween_evaluation/<key>/`` holds ``rows.json``, the method's ``.csv`` /
``.md`` tables and, in its success record, the MLflow run that logged them. The key hashes the
benchmark and inference settings, the model (its stage directory's own content key, or the
method's name for the untrained ones), the dataset's content hash and the benchmark's code, so a
rerun of the same inputs returns the finished tables at once instead of re-evaluating (Table I's seeds
and arms are not part of it: they choose which models are evaluated, not how); and,
like every stage, a build holds the key's lock, so two processes never evaluate into one finished
directory (issue 25).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Callable

from quadgen.metrics.inbetween import InbetweenBenchmarkConfig, write_tables
from quadgen.stages.config import QuadgenConfig, build_component
from tasks import stage

#: the benchmark's entry module (its import closure is the code in the key)
INBETWEEN_CODE = ("quadgen.metrics.inbetween",)


def cached_inbetween_evaluation(cfg: QuadgenConfig, flow: str, stage_name: str, model_dir: str, model_id: str,
                                dataset_dir: str, parent_run_id: str, rows_of: Callable[[Any], list[dict[str, Any]]],
                                table_name: str, model_name: str, log_evaluation: Callable[..., str],
                                extra_params: dict[str, str] | None = None,
                                code: tuple[str, ...] = ()) -> dict[str, Any]:
    """``rows_of(benchmark_config)`` evaluated once per key; ``{"rows", "csv", "markdown", "mlflow_run_id"}``.

    ``model_id``: what identifies the model (a content-addressed stage key, or a method name);
    ``log_evaluation``: :func:`tasks.generator.log_evaluation` (passed in: that module calls this one)."""
    manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
    # the benchmark's own settings (not Table I's seeds and arms: adding an arm re-evaluates nothing else)
    inputs = {"stage": stage_name, "model": model_id, "dataset": manifest["content_hash"], "table": table_name,
              "benchmark": json.dumps(dataclasses.asdict(cfg.evaluation.inbetween), sort_keys=True, default=str)}
    key = stage.stage_key(cfg, ("inference",), inputs, stage.code_fingerprint(*INBETWEEN_CODE, *code))

    def build(work: Path) -> dict[str, Any]:
        bcfg = build_component(InbetweenBenchmarkConfig, cfg.evaluation.inbetween, "evaluation.inbetween")
        rows = rows_of(bcfg)
        csv_path, md_path = write_tables(rows, work, name=table_name, model_name=model_name)
        (work / "rows.json").write_text(json.dumps(rows, default=str))
        run_id = log_evaluation(cfg, flow, stage_name, parent_run_id, rows, bcfg, model_dir, csv_path, md_path,
                                extra_params=extra_params)
        return {"mlflow_run_id": run_id, "method": model_name}

    out, summary, _ = stage.run_stage(cfg, "inbetween_evaluation", key, build, keep=None)
    return {"rows": json.loads((out / "rows.json").read_text()), "csv": str(out / f"{table_name}.csv"),
            "markdown": str(out / f"{table_name}.md"), "mlflow_run_id": summary["mlflow_run_id"]}
