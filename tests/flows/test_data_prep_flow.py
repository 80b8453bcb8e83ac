"""The data-prep flow as a user runs it: real Prefect flow runs, a real MLflow store, the real mocap."""

import json
import subprocess
import sys
from pathlib import Path

import mlflow
import pytest
from mlflow.tracking import MlflowClient

from quadgen.stages.config import load_config

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)

TAKES = "[trot, pace, run02, walk03]"


@pytest.fixture(scope="module")
def flow_runs(tmp_path_factory, mocap_dir, prefect_server):
    from flows.data_prep import data_prep_flow

    root = tmp_path_factory.mktemp("runs")
    cfg = load_config("smoke", overrides=[f"paths.run_root={root}", f"paths.data_dir={mocap_dir}",
                                          f"data.takes={TAKES}"])
    first = data_prep_flow(cfg)
    success = Path(first.dataset_dir) / "_SUCCESS"
    stamp = success.stat().st_mtime_ns
    second = data_prep_flow(cfg, out_dir=str(root / "exported"))
    return cfg, first, second, stamp


def test_outputs_are_written(flow_runs):
    cfg, first, _, _ = flow_runs
    retarget = Path(first.retarget_dir)
    dataset = Path(first.dataset_dir)
    assert retarget.parent == cfg.stage_dir("retarget") and dataset.parent == cfg.stage_dir("dataset")
    quality = json.loads((retarget / "quality.json").read_text())
    assert sorted(r["take"] for r in quality) == ["pace", "run02", "trot", "walk03"]
    # counted before the final clamp (small: smoothing overshoot), none after it
    assert all(r["joint_limit_violations_after_clamp"] == 0 for r in quality)
    assert all(r["joint_limit_excess_max_rad"] < 0.03 for r in quality)
    manifest = json.loads((dataset / "manifest.json").read_text())
    assert set(manifest["gaits"]) == {"gallop", "tripod", "trotting", "pacing"}
    for gait, entry in manifest["gaits"].items():
        for split in ("train", "test"):
            part = entry[split]
            assert part["frames"] == part["real"]["frames"] + part["synthetic"]["frames"]
    assert (dataset / "dataset" / "index.json").exists()
    assert list((dataset / "figures").glob("*.png"))


def test_second_run_is_served_from_the_cache(flow_runs):
    _, first, second, stamp = flow_runs
    assert second.dataset_dir == first.dataset_dir
    assert second.retarget_dir == first.retarget_dir
    assert (Path(second.dataset_dir) / "_SUCCESS").stat().st_mtime_ns == stamp
    exported = Path(second.out_dir)
    assert (exported / "manifest.json").read_text() == (Path(first.dataset_dir) / "manifest.json").read_text()


def test_mlflow_records_every_run(flow_runs):
    cfg, first, second, _ = flow_runs
    mlflow.set_tracking_uri(cfg.tracking_uri())
    client = MlflowClient()
    exp = client.get_experiment_by_name("quadgen-data_prep-smoke")
    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 4  # two parents, two stage runs
    assert all(r.info.status == "FINISHED" for r in runs)
    stage = client.get_run(first.mlflow_run_id)
    assert stage.data.tags["mlflow.parentRunId"] == first.mlflow_parent_run_id
    assert stage.data.tags["quadgen.profile"] == "smoke"
    assert stage.data.tags["prefect.flow_run_id"]
    assert stage.data.params["data.robot"] == "aliengo"
    artifacts = {a.path for a in client.list_artifacts(stage.info.run_id, "tables")}
    assert {"tables/retarget_quality.json", "tables/manifest.json", "tables/gait_labels.json"} <= artifacts
    manifest = json.loads((Path(first.dataset_dir) / "manifest.json").read_text())
    logged = stage.data.metrics
    assert logged["pacing.train.frames"] == manifest["gaits"]["pacing"]["train"]["frames"]


def test_cli_rejects_bad_config_before_work(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "quadgen.cli", "run", "data_prep", "--set", "data.fsp=3",
         "--set", f"paths.run_root={tmp_path}"],
        capture_output=True, text=True,
    )
    assert out.returncode == 2
    assert "unknown key 'data.fsp'" in out.stderr
    assert not any(tmp_path.iterdir())


def test_the_feasibility_gate_is_logged_with_the_dataset(flow_runs):
    """Issue 21: the gate's per-clip report beside the dataset and in the data-prep run (artifact + per-gait counts)."""
    cfg, first, _, _ = flow_runs
    dataset = Path(first.dataset_dir)
    gate = json.loads((dataset / "feasibility_gate.json").read_text())
    assert (dataset / "feasibility_gate.csv").exists() and (dataset / "feasibility_gate.md").exists()
    mlflow.set_tracking_uri(cfg.tracking_uri())
    client = MlflowClient()
    stage = client.get_run(first.mlflow_run_id)
    artifacts = {a.path for a in client.list_artifacts(stage.info.run_id, "tables")}
    assert {"tables/feasibility_gate.json", "tables/feasibility_gate.csv", "tables/feasibility_gate.md"} <= artifacts
    for gait in ("gallop", "tripod", "trotting", "pacing"):
        rows = [r for r in gate["clips"] if r["gait"] == gait]
        assert stage.data.metrics[f"feasibility.{gait}.clips"] == len(rows)
        assert stage.data.metrics[f"feasibility.{gait}.passed"] == sum(r["passed"] for r in rows)
    assert gate["amp_expert"]["tripod"]["clips"], "the tripod's AMP expert data is empty"
