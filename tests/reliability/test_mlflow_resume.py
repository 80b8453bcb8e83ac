"""A training stage killed by SIGKILL and rerun continues its MLflow run: one run, the whole history."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

pytestmark = pytest.mark.e2e  # real processes, a real SIGKILL, a real MLflow store
REPO = Path(__file__).resolve().parents[2]

STAGE = textwrap.dedent("""
    import json, os, signal, sys
    from pathlib import Path
    from quadgen.stages.config import load_config
    from tasks import stage, tracking, training

    root, kill_at = sys.argv[1], int(sys.argv[2])
    cfg = load_config("smoke", overrides=[f"paths.run_root={root}"])

    def build(work):
        done = int((work / "checkpoint").read_text()) if (work / "checkpoint").exists() else 0
        with training.resumable_stage_run(cfg, "demo", "train_demo", parent, work) as (run_id, resumed):
            if not resumed:
                tracking.log_params({"lr": 0.1}, run_id)
            for step in range(done, 10):
                tracking.log_metrics(run_id, {"pae.loss": 1.0 / (step + 1)}, step=step)
                (work / "checkpoint").write_text(str(step + 1))
                if step + 1 == kill_at:
                    os.kill(os.getpid(), signal.SIGKILL)  # no handler, no atexit: like the OOM killer
        return {"mlflow_run_id": run_id}

    with tracking.flow_run(cfg, "demo") as run:
        parent = run.info.run_id
        out, summary, _ = stage.run_resumable_stage(cfg, "demo", "k", build)
    print(json.dumps({"parent": parent, "run": summary["mlflow_run_id"]}))
""")


def run_stage(root: Path, kill_at: int) -> subprocess.CompletedProcess:
    env = os.environ | {"PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-c", STAGE, str(root), str(kill_at)], env=env, capture_output=True,
                          text=True, timeout=300)


def test_sigkill_then_rerun_continues_the_same_run(tmp_path):
    import json

    first = run_stage(tmp_path, kill_at=4)
    assert first.returncode == -9, first.stderr[-2000:]
    second = run_stage(tmp_path, kill_at=-1)
    assert second.returncode == 0, second.stderr[-2000:]
    ids = json.loads(second.stdout.strip().splitlines()[-1])
    client = MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}")
    runs = client.search_runs([e.experiment_id for e in client.search_experiments()])
    trains = [r for r in runs if r.info.run_name == "train_demo"]
    assert len(trains) == 1 and trains[0].info.run_id == ids["run"]
    (train,) = trains
    assert train.info.status == "FINISHED" and train.data.tags["quadgen.resumes"] == "1"
    assert train.data.tags["mlflow.parentRunId"] == ids["parent"]  # under the flow run that finished it
    steps = [m.step for m in client.get_metric_history(train.info.run_id, "pae.loss")]
    assert sorted(steps) == list(range(10)), steps  # steps 0-3 before the kill, 4-9 after, none twice
    assert train.data.params == {"lr": "0.1"}
    parents = sorted(r.info.status for r in runs if r.info.run_name != "train_demo")
    assert parents == ["FINISHED", "KILLED"]  # the killed flow run was closed by the rerun
