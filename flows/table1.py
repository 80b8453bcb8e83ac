"""Table I flow: ours, RSMT and the fair arms trained and evaluated over the profile's seeds, compared per gait.

``quadgen report table1 --profile smoke`` writes ``reports/<profile>/table1.{md,csv,tex}``
and logs the table, the files and the run ids of every number to MLflow. The arms of
``evaluation.table1_arms`` (:mod:`quadgen.reports.table1_arms`) train with the headline's
budget and seeds, one setting changed, and are rows of the same table.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from prefect import flow

from flows.data_prep import data_prep_flow
from flows.train_generator import train_generator_flow
from flows.train_rsmt import train_rsmt_flow
from quadgen.reports.table1 import METHODS, build_table1, write_table1
from quadgen.reports.table1_arms import Table1Arm, arm_spec, endpoint_corrected_methods, headline_text
from quadgen.stages.config import QuadgenConfig, generator_config, load_config, rsmt_config, with_section_overrides
from tasks import generator as g
from tasks import rsmt as r
from tasks import tracking
from tasks.baselines import evaluate_baselines_task
from tasks.results import BenchmarkRun, GeneratorRun, Table1Run


@flow(name="table1", log_prints=True, validate_parameters=False)
def table1_flow(cfg: QuadgenConfig | None = None, parent_run_id: str | None = None,
                dataset_dir: str | None = None) -> Table1Run:
    """``dataset_dir``: the dataset of a data prep the caller already ran; None runs data prep once
    here. Every seed's generator and RSMT train on that one dataset (data prep does not depend on
    the seed), so the flow never passes through data prep more than once."""
    cfg = cfg or load_config("smoke")
    with tracking.parent_run(cfg, "table1", parent_run_id) as parent_id:
        arms = [arm_spec(name) for name in cfg.evaluation.table1_arms]
        rows: dict[str, list[list[dict[str, Any]]]] = {m: [] for m in ("rsmt", "ours", *(a.name for a in arms))}
        runs: dict[str, list[str]] = {m: [] for m in rows}
        if dataset_dir is None:
            dataset_dir = data_prep_flow(cfg, parent_run_id=parent_id).dataset_dir
        generator_dirs: dict[int, str] = {}
        for seed in cfg.evaluation.table1_seeds:
            seeded = cfg.model_copy(update={"seed": seed})
            ours = train_generator_flow(seeded, parent_run_id=parent_id, dataset_dir=dataset_dir)
            rsmt = train_rsmt_flow(seeded, parent_run_id=parent_id, dataset_dir=dataset_dir)
            rows["ours"].append(ours.evaluation_rows)
            rows["rsmt"].append(rsmt.evaluation_rows)
            runs["ours"].append(ours.evaluation_run_id)
            runs["rsmt"].append(rsmt.evaluation_run_id)
            generator_dirs[seed] = ours.generator_dir
            for arm in arms:
                done = _arm_run(seeded, arm, ours, parent_id, dataset_dir)
                rows[arm.name].append(done.rows)
                runs[arm.name].append(done.mlflow_run_id)
        baselines = evaluate_baselines_task(cfg, dataset_dir, parent_id)
        for method in ("lerp", "hold"):
            rows[method] = [baselines[method].rows]
            runs[method] = [baselines[method].mlflow_run_id]
        manifest = json.loads((Path(dataset_dir) / "manifest.json").read_text())
        provenance = {
            "profile": cfg.profile,
            "seeds": list(cfg.evaluation.table1_seeds),
            "git_commit": tracking.git_commit(),
            "machine": tracking.machine_line(),
            "config_hash": cfg.section_hash(),
            "data_manifest_hash": manifest["content_hash"],
            "mlflow_evaluation_runs_ours": runs["ours"],
            "mlflow_evaluation_runs_rsmt": runs["rsmt"],
            "mlflow_evaluation_runs_lerp": runs["lerp"],
            "mlflow_evaluation_runs_hold": runs["hold"],
            **{f"mlflow_evaluation_runs_{a.name}": runs[a.name] for a in arms},
            "mlflow_evaluation_run_ground_truth": baselines["ground_truth"].mlflow_run_id,
            "mlflow_parent_run": parent_id,
        }
        ours_correction = generator_config(cfg).sampler.target_correction
        table = build_table1(rows, length=cfg.evaluation.table1_length, provenance=provenance,
                             ground_truth=baselines["ground_truth"].rows,
                             endpoint_corrected=endpoint_corrected_methods(
                                 ours_correction, rsmt_config(cfg).sampler.target_correction,
                                 [a.name for a in arms]),
                             headline=headline_text(generator_config(cfg).sampler.target_correction,
                                                    cfg.inference.foot_lock.enabled,
                                                    cfg.evaluation.inbetween.context_frames), resamples=cfg.evaluation.inbetween.bootstrap,
                             bootstrap_seed=cfg.evaluation.inbetween.bootstrap_seed)
        paths = write_table1(table, cfg.reports_dir())
        with tracking.stage_run(cfg, "table1", "table1", parent_id) as run_id:
            tracking.log_params({k: json.dumps(v) if not isinstance(v, str) else v for k, v in provenance.items()}, run_id)
            tracking.log_metrics(run_id, table_metrics(table))
            tracking.log_table(run_id, table_rows(table), "tables/table1.json")
            for path in paths.values():
                tracking.log_artifact(run_id, path, "table1")
        return Table1Run(table={k: str(v) for k, v in paths.items()}, mlflow_run_id=run_id, provenance=provenance,
                         table_data=table, dataset_dir=dataset_dir, generator_dirs=generator_dirs,
                         # the generator the AMP flow uses: the profile's own seed when Table I trained it
                         generator_dir=generator_dirs.get(cfg.seed, generator_dirs[cfg.evaluation.table1_seeds[0]]))


def _arm_run(cfg: QuadgenConfig, arm: Table1Arm, ours: GeneratorRun, parent_id: str, dataset_dir: str
             ) -> BenchmarkRun:
    """One seed of a fair arm: its own networks (trained with the arm's overrides, the headline's budget), or
    the headline generator evaluated another way; evaluated on the same benchmark, tagged with the arm."""
    if arm.trains == "ours" and not arm.retrains:
        return g.evaluate_generator_task(cfg, ours.generator_dir, dataset_dir, parent_id,
                                         phase_source=arm.phase_source, method=arm.name)
    arm_cfg = with_section_overrides(cfg, "generator" if arm.trains == "ours" else "rsmt", dict(arm.overrides))
    if arm.trains == "ours":
        generator_dir = g.train_generator_task(arm_cfg, g.generator_key(arm_cfg, dataset_dir), dataset_dir, parent_id)
        return g.evaluate_generator_task(arm_cfg, generator_dir, dataset_dir, parent_id,
                                         phase_source=arm.phase_source, method=arm.name)
    rsmt_dir = r.train_rsmt_task(arm_cfg, r.rsmt_key(arm_cfg, dataset_dir), dataset_dir, parent_id)
    return r.evaluate_rsmt_task(arm_cfg, rsmt_dir, dataset_dir, parent_id, method=arm.name)


def table_metrics(table: dict[str, Any]) -> dict[str, float]:
    out = {}
    for block in table["blocks"] + table.get("plausibility", []):
        for gait, cell in block["cells"].items():
            for method in METHODS:
                if method in cell and cell[method]["mean"] is not None:
                    out[f"{block['key']}.{method}.{gait}"] = float(cell[method]["mean"])
            if cell.get("ratio_ours_over_rsmt") is not None:
                out[f"{block['key']}.ratio.{gait}"] = float(cell["ratio_ours_over_rsmt"])
    # how many cells each comparison won, lost, left within its interval or could not count (by construction)
    for pair, counts in table.get("tally", {}).items():
        for outcome, n in counts.items():
            out[f"verdicts.{pair}.{outcome.replace(' ', '_').replace('(', '').replace(')', '')}"] = float(n)
    return out


def table_rows(table: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for block in table["blocks"] + table.get("plausibility", []):
        for gait, cell in block["cells"].items():
            rows.append({"block": block["key"], "gait": gait,
                         "rsmt_mean": cell["rsmt"]["mean"], "rsmt_std": cell["rsmt"]["std"],
                         "ours_mean": cell["ours"]["mean"], "ours_std": cell["ours"]["std"],
                         "lerp_mean": cell.get("lerp", {}).get("mean"), "hold_mean": cell.get("hold", {}).get("mean"),
                         "ground_truth": cell.get("ground_truth"),
                         "ratio_ours_over_rsmt": cell.get("ratio_ours_over_rsmt"),
                         "ours_beats_lerp": cell.get("ours_beats_lerp"),
                         "ours_better": cell.get("ours_better"),
                         "paper_rsmt": (cell.get("paper") or {}).get("rsmt"),
                         "paper_ours": (cell.get("paper") or {}).get("ours"),
                         # the fair arms' means and every comparison's verdict (issue 23)
                         **{f"{m}_mean": cell[m]["mean"] for m in METHODS if m in cell and m not in
                            ("rsmt", "ours", "lerp", "hold")},
                         **{name: v["word"] for name, v in cell["vs"].items()}})
    return rows
