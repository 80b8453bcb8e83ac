"""Table I from fresh runs: ours and RSMT trained, evaluated, compared; numbers match MLflow."""

import json
import csv
from pathlib import Path

import mlflow
import pytest
from mlflow.tracking import MlflowClient


pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)


@pytest.fixture(scope="module")
def table1(paper_run):
    """Table I of the smoke paper flow's run root: every training is cached, the table is rebuilt."""
    from flows.table1 import table1_flow

    cfg = paper_run[0]
    return cfg, table1_flow(cfg)


def test_table_files_and_structure(table1):
    cfg, result = table1
    md = Path(result.table["md"])
    assert md.parent == cfg.reports_dir() and md.name == "table1.md"
    text = md.read_text()
    for gait in ("gallop", "tripod", "trotting", "pacing"):
        assert gait in text
    assert "RSMT" in text and "ours" in text
    assert "linear interpolation" in text and "hold last frame" in text and "ground truth" in text
    assert "style accuracy" in text and "Test windows per gait" in text
    assert "paper (reference, not measured here)" in text
    assert Path(result.table["tex"]).read_text().count("\\\\") >= 4
    rows = list(csv.DictReader(open(result.table["csv"])))
    assert rows, "empty csv"


def test_numbers_equal_the_logged_mlflow_metrics(table1):
    cfg, result = table1
    mlflow.set_tracking_uri(cfg.tracking_uri())
    client = MlflowClient()
    logged = client.get_run(result.mlflow_run_id).data.metrics
    prov = result.provenance
    ours_eval = client.get_run(prov["mlflow_evaluation_runs_ours"][0]).data.metrics
    rsmt_eval = client.get_run(prov["mlflow_evaluation_runs_rsmt"][0]).data.metrics
    lerp_eval = client.get_run(prov["mlflow_evaluation_runs_lerp"][0]).data.metrics
    hold_eval = client.get_run(prov["mlflow_evaluation_runs_hold"][0]).data.metrics
    checked = 0
    for gait in ("gallop", "tripod", "trotting", "pacing"):
        for block, metric in (("last_frame", "l2_pos_last"), ("whole_clip", "l2_pos_mean")):
            for method, source in (("ours", ours_eval), ("rsmt", rsmt_eval), ("lerp", lerp_eval),
                                   ("hold", hold_eval)):
                key = f"{block}.{method}.{gait}"
                per_length = [v for k, v in source.items() if k.startswith(f"eval/{gait}.len") and k.endswith(f".{metric}")]
                if not per_length:
                    assert key not in logged
                    continue
                assert logged[key] == pytest.approx(sum(per_length) / len(per_length), rel=1e-9)
                checked += 1
    assert checked >= 16
    # the files hold the same numbers
    table_json = client.load_table(experiment_id=client.get_run(result.mlflow_run_id).info.experiment_id,
                                   artifact_file="tables/table1.json", run_ids=[result.mlflow_run_id])
    for _, row in table_json.iterrows():
        if row["ours_mean"] == row["ours_mean"] and row["ours_mean"] is not None:
            # MLflow writes tables through pandas' JSON (10 decimal places): 5e-11 absolute rounding
            assert logged[f"{row['block']}.ours.{row['gait']}"] == pytest.approx(row["ours_mean"], rel=1e-9, abs=1e-10)


def test_provenance_is_complete(table1):
    _, result = table1
    prov = result.provenance
    assert prov["profile"] == "smoke" and prov["seeds"] == [0]
    assert prov["git_commit"] and prov["data_manifest_hash"]
    assert len(prov["mlflow_evaluation_runs_ours"]) == len(prov["mlflow_evaluation_runs_rsmt"]) == 1


def test_table1_passes_through_data_prep_once(table1):
    """Run on its own, Table I does data prep once and hands the dataset to every seed's generator
    and RSMT flow (they used to re-enter data prep, one data-prep run each)."""
    cfg, result = table1
    client = MlflowClient(cfg.tracking_uri())
    parent = result.provenance["mlflow_parent_run"]
    runs = [r for r in client.search_runs([e.experiment_id for e in client.search_experiments()], max_results=1000)
            if r.data.tags.get("mlflow.parentRunId") == parent and r.data.tags.get("quadgen.stage") == "data_prep"]
    assert len(runs) == 1, [r.info.run_id for r in runs]
    logged = json.loads(Path(client.download_artifacts(runs[0].info.run_id, "manifest.json")).read_text())
    assert logged["content_hash"] == result.provenance["data_manifest_hash"]
