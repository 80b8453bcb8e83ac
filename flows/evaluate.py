"""Evaluation flow: every trained policy in every configured simulator, and the mocap-vs-generated table.

``quadgen run evaluate --profile smoke`` (trains what is missing through the
AMP flow, all cached). Writes ``<run_root>/<profile>/evaluation/comparison.{csv,md,json}``
and logs the table with the run ids of every number to MLflow.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import pandas as pd
from prefect import flow

from flows.train_amp import policy_task_runner, train_amp_flow
from quadgen.evaluation.amp_report import claim_rows
from quadgen.reports.report import format_value
from quadgen.stages.config import ARMS, QuadgenConfig, load_config
from quadgen.stages.evaluation import comparison_rows
from quadgen.utils.io import atomic_write_json, atomic_write_text
from tasks import evaluate as e
from tasks import tracking
from tasks.results import AmpRun, EvaluationRun


def evaluate_flow(cfg: QuadgenConfig | None = None, parent_run_id: str | None = None,
                  amp: AmpRun | None = None) -> EvaluationRun:
    cfg = cfg or load_config("smoke")
    runner = policy_task_runner(cfg, cfg.amp.max_workers)
    return _evaluate_flow.with_options(task_runner=runner)(cfg, parent_run_id, amp)


@flow(name="evaluate", log_prints=True, validate_parameters=False)
def _evaluate_flow(cfg: QuadgenConfig, parent_run_id: str | None, amp: AmpRun | None) -> EvaluationRun:
    with tracking.parent_run(cfg, "evaluate", parent_run_id) as run_id:
        started = time.time()
        amp = amp or train_amp_flow(cfg, parent_run_id=run_id)
        dataset_dir = amp.dataset_dir
        submitted = [(name, sim, e.evaluate_policy_task.submit(
            cfg, e.evaluation_key(cfg, policy_dir, sim, dataset_dir), policy_dir, sim, dataset_dir, run_id))
            for name, policy_dir in amp.policies.items() for sim in cfg.policy_eval.simulators]
        results = [f.result() for _, _, f in submitted]
        rows = comparison_rows(results)
        verdicts = claim_rows(results, cfg.policy_eval.statistics.statistics())
        out = cfg.stage_dir("evaluation")
        paths = write_comparison(rows, results, out, format_value)
        with tracking.stage_run(cfg, "evaluate", "amp_comparison", run_id) as table_run:
            tracking.log_table(table_run, rows, "tables/amp_comparison.json")
            for p in paths.values():
                tracking.log_artifact(table_run, p, "amp_comparison")
            tracking.log_metrics(table_run, comparison_metrics(rows) | verdict_metrics(verdicts))
            tracking.log_table(table_run, verdicts, "tables/claim_verdicts.json")
            tracking.log_dict(table_run, {f"{r['gait']}-{r['arm']}-s{r['seed']}-{r['simulator']}": r["mlflow_run_id"]
                                          for r in results}, "amp_comparison/evaluation_runs.json")
        seconds = round(time.time() - started, 2)
        tracking.log_metrics(run_id, {"evaluate_flow_seconds": seconds})
        return EvaluationRun(results=results, comparison_rows=rows, comparison={k: str(v) for k, v in paths.items()},
                             comparison_run_id=table_run, amp=amp, mlflow_parent_run_id=run_id, seconds=seconds)


def _arms(rows: list[dict[str, Any]]) -> list[str]:
    return [a for a in ARMS if any(a in r for r in rows)]


def comparison_metrics(rows: list[dict[str, Any]]) -> dict[str, float]:
    out = {}
    for r in rows:
        for arm in _arms(rows):
            if r.get(arm) is not None:
                # `/`-grouped: one MLflow chart section per gait instead of ~800 flat keys (the whole
                # table is also logged, tables/amp_comparison.json)
                out[f"{r['gait']}/{r['simulator']}/{r['metric']}.{arm}"] = float(r[arm])
    return out


def verdict_metrics(verdicts: list[dict[str, Any]]) -> dict[str, float]:
    """The claim verdicts as MLflow metrics, grouped as the comparison's: ``<gait>/<sim>/<claim>.<stat>_vs_<control>``
    for the difference, its interval, the Holm-adjusted p-value and the minimum detectable difference
    of each tested comparison."""
    out = {}
    for v in verdicts:
        if v.get("ci_lo") is None or not math.isfinite(v["ci_lo"]):
            continue  # untested (one seed in an arm): no interval, and a lone difference is no result
        for stat in ("difference", "ci_lo", "ci_hi", "p_holm", "mde"):
            if v.get(stat) is not None and math.isfinite(v[stat]):
                out[f"{v['gait']}/{v['simulator']}/{v['claim']}.{stat}_vs_{v['control']}"] = float(v[stat])
    return out


def write_comparison(rows, results, out: Path, fmt) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame(rows)
    arms = _arms(rows)
    header = ("| gait | simulator | metric | " + " | ".join(arms) + " | generated - mocap |\n|"
              + "---|" * (len(arms) + 4) + "\n")
    lines = []
    for r in rows:
        diff = None if r["mocap"] is None or r["generated"] is None else r["generated"] - r["mocap"]
        lines.append(f"| {r['gait']} | {r['simulator']} | {r['metric']} | "
                     + " | ".join(fmt(r.get(a)) for a in arms) + f" | {fmt(diff)} |")
    paths = {"csv": out / "comparison.csv", "md": out / "comparison.md", "json": out / "comparison.json"}
    atomic_write_text(paths["csv"], df.to_csv(index=False))
    atomic_write_text(paths["md"], header + "\n".join(lines) + "\n")
    atomic_write_json(paths["json"], {"rows": rows, "evaluations": [
        {k: r[k] for k in ("gait", "arm", "seed", "simulator", "dir", "mlflow_run_id")} for r in results]})
    return paths
