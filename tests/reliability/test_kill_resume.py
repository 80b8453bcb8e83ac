"""Killed flows resume, and leave no MLflow run RUNNING: real processes, real signals, real MLflow."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)

TAKES = "[run02, walk00, walk03, trot, pace]"
ITERATIONS = 30


def amp_command(root: Path, *extra: str) -> list[str]:
    sets = [f"paths.run_root={root}", f"data.takes={TAKES}", "amp.gaits=[trotting]", "amp.arms=[mocap]",
            f"amp.iterations={ITERATIONS}", "amp.save_interval=1", "amp.num_envs=8", *extra]
    return [sys.executable, "-m", "quadgen.cli", "run", "amp", "--profile", "smoke"] + [a for s in sets for a in ("--set", s)]


def start(cmd: list[str], cwd: Path, log: Path, mocap_dir: Path) -> subprocess.Popen:
    env = os.environ | {"QUADGEN_DATA_DIR": str(mocap_dir), "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    return subprocess.Popen(cmd, cwd=cwd, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


def checkpoints(root: Path) -> list[Path]:
    return sorted(root.glob("smoke/amp/*.partial/checkpoints/model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))


def wait_for_checkpoint(proc: subprocess.Popen, root: Path, at_least: int, log: Path, timeout: float = 400) -> int:
    deadline = time.time() + timeout
    while time.time() < deadline:
        found = checkpoints(root)
        if found and int(found[-1].stem.split("_")[1]) >= at_least:
            return int(found[-1].stem.split("_")[1])
        if proc.poll() is not None:
            pytest.fail(f"the flow ended (rc {proc.returncode}) before checkpoint {at_least}:\n{log.read_text()[-3000:]}")
        time.sleep(0.2)
    proc.kill()
    pytest.fail(f"no checkpoint {at_least} within {timeout} s:\n{log.read_text()[-3000:]}")


def runs_by_status(root: Path) -> dict[str, list]:
    client = MlflowClient(f"sqlite:///{root / 'mlflow.db'}")
    exps = [e.experiment_id for e in client.search_experiments()]
    out: dict[str, list] = {}
    for r in client.search_runs(exps, max_results=1000):
        out.setdefault(r.info.status, []).append(r)
    return out


@pytest.mark.slow
def test_sigkill_then_rerun_resumes_from_the_checkpoint(tmp_path, mocap_dir):
    root = tmp_path / "runs"
    log = tmp_path / "first.log"
    proc = start(amp_command(root), tmp_path, log, mocap_dir)
    killed_at = wait_for_checkpoint(proc, root, 3, log)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(30)
    running = runs_by_status(root).get("RUNNING", [])
    assert {r.info.run_name for r in running} >= {"train_policy-trotting-mocap-s0"}, "SIGKILL leaves runs RUNNING"
    assert not list(root.glob("smoke/amp/*/_SUCCESS")), "a killed policy must not look finished"

    second = subprocess.run(amp_command(root), cwd=tmp_path, capture_output=True, text=True, timeout=600,
                            env=os.environ | {"QUADGEN_DATA_DIR": str(mocap_dir)})
    assert second.returncode == 0, second.stdout[-3000:] + second.stderr[-3000:]
    assert "[rl] resumed from" in second.stdout + second.stderr

    import json

    (policy_dir,) = [p.parent for p in root.glob("smoke/amp/*/policy.json")]
    doc = json.loads((policy_dir / "policy.json").read_text())
    assert doc["iterations_done"] == ITERATIONS
    resumed_it = int(Path(doc["resumed_from"]).stem.split("_")[1])
    assert resumed_it >= killed_at  # the newest checkpoint at the kill (or one written just after it)

    status = runs_by_status(root)
    assert not status.get("RUNNING"), [r.info.run_name for r in status["RUNNING"]]
    assert "amp-smoke" in {r.info.run_name for r in status.get("KILLED", [])}  # the killed flow's parent run
    trains = [r for rs in status.values() for r in rs if r.info.run_name == "train_policy-trotting-mocap-s0"]
    assert len(trains) == 1, "the resumed training continues its MLflow run instead of starting a second"
    (train,) = trains
    assert train.info.status == "FINISHED" and train.data.tags["quadgen.resumes"] == "1"
    finished_parent = [r for r in status["FINISHED"] if r.info.run_name == "amp-smoke"]
    assert train.data.tags["mlflow.parentRunId"] == finished_parent[0].info.run_id
    client = MlflowClient(f"sqlite:///{root / 'mlflow.db'}")
    steps = {m.step for m in client.get_metric_history(train.info.run_id, "rl/Loss/surrogate")}
    # one run, the whole history: iterations before the kill and after the resume
    assert steps == set(range(ITERATIONS)), sorted(steps)


@pytest.mark.slow
def test_sigterm_ends_runs_failed_and_keeps_the_partial_work(tmp_path, mocap_dir):
    root = tmp_path / "runs"
    log = tmp_path / "term.log"
    proc = start(amp_command(root), tmp_path, log, mocap_dir)
    wait_for_checkpoint(proc, root, 1, log)
    os.kill(proc.pid, signal.SIGTERM)
    rc = proc.wait(120)
    assert rc != 0
    status = runs_by_status(root)
    assert not status.get("RUNNING"), [r.info.run_name for r in status["RUNNING"]]
    failed = {r.info.run_name for r in status.get("FAILED", [])}
    assert {"train_policy-trotting-mocap-s0", "amp-smoke"} <= failed
    assert checkpoints(root), "the checkpoints of the interrupted training are kept for the resume"
