"""The dashboards as their users see them: one MLflow experiment per flow and profile
holding the whole run tree, tags to group by, the model-training view link, and
runs in the Prefect dashboard of ``quadgen services up``. Real Prefect flow runs,
a real MLflow store, real servers on 127.0.0.1."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient
from prefect import flow

from quadgen.stages.config import load_config
from tasks import tracking

pytestmark = pytest.mark.e2e

TAKES = "[trot, pace, run02, walk03]"
REPO = Path(__file__).resolve().parents[2]


@flow(name="tree-child", validate_parameters=False)
def _child_flow(cfg, parent_run_id: str | None = None) -> str:
    with tracking.parent_run(cfg, "amp", parent_run_id) as run_id:
        with tracking.stage_run(cfg, "amp", "train_policy-trotting-mocap-s3", run_id,
                                tags={"gait": "trotting", "arm": "mocap", "seed": 3}) as stage_id:
            tracking.log_metrics(stage_id, {"rl/Loss/surrogate": 0.5})
        return run_id


@flow(name="tree-parent", validate_parameters=False)
def _parent_flow(cfg) -> str:
    from flows.data_prep import data_prep_flow

    with tracking.parent_run(cfg, "paper", None) as run_id:
        _child_flow(cfg, parent_run_id=run_id)
        data_prep_flow(cfg, parent_run_id=run_id)  # a real sub-flow with its own stage run
        return run_id


def test_nested_flows_keep_the_whole_tree_in_the_parents_experiment(tmp_path, mocap_dir, prefect_server):
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}", f"paths.data_dir={mocap_dir}",
                                          f"data.takes={TAKES}"])
    parent_id = _parent_flow(cfg)
    client = MlflowClient(cfg.tracking_uri())
    exp = client.get_experiment_by_name("quadgen-paper-smoke")
    assert exp.tags[tracking.EXPERIMENT_KIND_TAG] == "custom_model_development"
    runs = {r.info.run_name: r for r in client.search_runs([exp.experiment_id])}
    assert set(runs) == {"paper-smoke", "train_policy-trotting-mocap-s3", "data_prep"}
    # Nothing of this flow run went to another experiment (the sub-flows' own experiments stay empty).
    others = [e.experiment_id for e in client.search_experiments() if e.experiment_id != exp.experiment_id]
    assert not others or not client.search_runs(others)
    for name in ("train_policy-trotting-mocap-s3", "data_prep"):
        assert runs[name].data.tags["mlflow.parentRunId"] == parent_id
    policy = runs["train_policy-trotting-mocap-s3"].data.tags
    assert (policy["gait"], policy["arm"], policy["seed"], policy["stage"]) == ("trotting", "mocap", "3", "train_policy")
    for run in runs.values():
        tags = run.data.tags
        assert tags["profile"] == "smoke" and tags["commit"] and tags["stage"]
        assert tags["seed"] == ("3" if "gait" in tags else str(cfg.seed))
        assert tracking.git_commit().startswith(tags["commit"].removesuffix("-dirty"))
    # The runs table can be grouped: a search by tag finds the stage.
    found = client.search_runs([exp.experiment_id], filter_string="tags.gait = 'trotting' and tags.arm = 'mocap'")
    assert [r.info.run_name for r in found] == ["train_policy-trotting-mocap-s3"]
    url = tracking.experiment_url("http://127.0.0.1:5000", exp.experiment_id)
    assert url == f"http://127.0.0.1:5000/#/experiments/{exp.experiment_id}/runs?workflowType=machine_learning"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_cli_run_reports_to_the_services_dashboards(tmp_path, mocap_dir):
    """With `services up` running, `quadgen run` shows in its Prefect dashboard and prints both links."""
    from quadgen.stages.ops_config import ServicesConfig
    from quadgen.ops.services import services_down, services_up

    prefect_port, mlflow_port = _free_port(), _free_port()
    sets = [f"paths.run_root={tmp_path / 'runs'}", f"paths.data_dir={mocap_dir}", f"data.takes={TAKES}",
            f"services.prefect_port={prefect_port}", f"services.mlflow_port={mlflow_port}"]
    cfg = load_config("smoke", overrides=sets)
    svc = ServicesConfig(prefect_port=prefect_port, mlflow_port=mlflow_port, startup_timeout_s=150)
    up = {s.name: s for s in services_up(cfg, svc)}
    try:
        env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")} | {
            "PYTHONPATH": str(REPO), "PREFECT_HOME": str(tmp_path / "client-home")}
        cmd = [sys.executable, "-m", "quadgen.cli", "run", "data_prep"] + [a for s in sets for a in ("--set", s)]
        proc = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        result = json.loads(proc.stdout[proc.stdout.index("{"):])
        run = MlflowClient(cfg.tracking_uri()).get_run(result["mlflow_parent_run_id"])
        exp = run.info.experiment_id
        assert (f"MLflow runs:  {up['mlflow'].url}/#/experiments/{exp}/runs?workflowType=machine_learning"
                in proc.stderr)
        flow_run_id = run.data.tags["prefect.flow_run_id"]
        assert f"Prefect run:  {up['prefect'].url}/runs/flow-run/{flow_run_id}" in proc.stderr
        # The flow run is in the services server's database, completed.
        with urllib.request.urlopen(f"{up['prefect'].url}/api/flow_runs/{flow_run_id}", timeout=10) as r:
            doc = json.loads(r.read())
        assert doc["state_type"] == "COMPLETED"
        # The MLflow server serves the experiment as the link says.
        with urllib.request.urlopen(f"{up['mlflow'].url}/api/2.0/mlflow/experiments/get?experiment_id={exp}",
                                    timeout=10) as r:
            assert json.loads(r.read())["experiment"]["name"] == "quadgen-data_prep-smoke"
    finally:
        services_down(cfg, svc)


def test_flow_eta_reads_the_last_finished_parent_past_its_many_stages(tmp_path):
    cfg = load_config("smoke", overrides=[f"paths.run_root={tmp_path}"])
    assert tracking.previous_stage_seconds(cfg, "paper") == {}
    with tracking.flow_run(cfg, "paper") as run:
        for i in range(25):  # more stage runs than one search page of the newest runs
            with tracking.stage_run(cfg, "paper", f"stage-{i}", run.info.run_id):
                pass
        tracking.log_metrics(run.info.run_id, {"seconds.data_prep": 3.0, "seconds.table1": 40.0, "other": 1.0})
    try:  # a failed run afterwards is not a reference
        with tracking.flow_run(cfg, "paper") as failed:
            tracking.log_metrics(failed.info.run_id, {"seconds.data_prep": 99.0})
            raise RuntimeError("boom")
    except RuntimeError:
        pass
    assert tracking.previous_stage_seconds(cfg, "paper") == {"data_prep": 3.0, "table1": 40.0}
