"""Task runners from the cluster config, exercised by real flows on a real (temporary) Prefect server."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from prefect import flow, task

from quadgen.stages.ops_config import ClusterConfig
from tasks.runners import RunnerError, task_runner

pytestmark = pytest.mark.e2e  # end-to-end tier of .ci/run (flows, servers, reliability)


@task
def worker_pid(x: int) -> tuple[int, int]:
    time.sleep(0.3)  # long enough that one worker cannot drain the queue alone
    return x * x, os.getpid()


def _map_squares(runner) -> list[tuple[int, int]]:
    @flow(task_runner=runner)
    def squares(n: int) -> list[tuple[int, int]]:
        return [f.result() for f in worker_pid.map(range(n))]

    return squares(8)


def test_dask_local_cluster_runs_tasks_on_two_worker_processes(prefect_server):
    from prefect_dask import DaskTaskRunner

    runner = task_runner(ClusterConfig(kind="dask", n_workers=2))
    assert isinstance(runner, DaskTaskRunner)
    results = _map_squares(runner)
    assert [value for value, _ in results] == [x * x for x in range(8)]
    pids = {pid for _, pid in results}
    assert len(pids) == 2 and os.getpid() not in pids


def test_local_process_pool_runs_tasks_outside_the_flow_process(prefect_server):
    from prefect.task_runners import ProcessPoolTaskRunner

    runner = task_runner(ClusterConfig(kind="local", n_workers=2))
    assert isinstance(runner, ProcessPoolTaskRunner)
    results = _map_squares(runner)
    assert [value for value, _ in results] == [x * x for x in range(8)]
    pids = {pid for _, pid in results}
    assert 1 <= len(pids) <= 2 and os.getpid() not in pids


def test_dask_address_is_passed_through():
    runner = task_runner(ClusterConfig(kind="dask", address="tcp://10.0.0.5:8786"))
    assert runner.address == "tcp://10.0.0.5:8786"


def test_ray_missing_is_a_clear_error(monkeypatch):
    # Ray is an optional extra; without it the runner says how to install it.
    monkeypatch.setitem(sys.modules, "prefect_ray", None)
    with pytest.raises(RunnerError, match=r"pip install -e '\.\[ray\]'"):
        task_runner(ClusterConfig(kind="ray"))


# A flow process as `quadgen run` makes it: flow_runtime's temporary server, the process-pool runner.
# It prints the task runs that server recorded for the flow run and any Prefect server this process
# started besides its own.
_PROCESS_POOL_FLOW = r'''
import subprocess, sys, time
from pathlib import Path
import httpx
from prefect import flow, task
from quadgen.ops.prefect_server import flow_runtime
from quadgen.stages.ops_config import ClusterConfig
from tasks.runners import task_runner

@task
def square(x):
    time.sleep(0.5)
    return x * x

@flow(task_runner=task_runner(ClusterConfig(kind="local", n_workers=2)))
def squares():
    return [f.result() for f in square.map(range(3))]

def servers_started_here(own_port):
    ps = subprocess.run(["ps", "-eo", "ppid=,args="], capture_output=True, text=True).stdout.splitlines()
    return [l for l in ps if l.split(None, 1)[0] == str(__import__("os").getpid()) and "uvicorn" in l
            and f"--port {own_port}" not in l]

if __name__ == "__main__":
    import prefect.context
    before = prefect.context.GLOBAL_SETTINGS_CONTEXT
    with flow_runtime(Path(sys.argv[1])) as api:
        state = squares(return_state=True)
        run_id = str(state.state_details.flow_run_id)
        deadline, names = time.time() + 30, []
        while time.time() < deadline:  # the server records task runs from their events, a moment later
            rows = httpx.post(f"{api}/task_runs/filter", json={"flow_runs": {"id": {"any_": [run_id]}}}).json()
            names = sorted(r["state_type"] for r in rows)
            if len(names) == 3:
                break
            time.sleep(0.5)
        print("TASK_RUNS", names)
        print("OTHER_SERVERS", servers_started_here(api.rsplit(":", 1)[1].split("/")[0]))
    print("GLOBAL_SETTINGS_RESTORED", prefect.context.GLOBAL_SETTINGS_CONTEXT is before)
'''


def test_process_pool_flow_reports_to_the_flows_own_server_only(tmp_path):
    """The runner forwards its workers' events from a thread of the flow process. That thread read
    Prefect's import-time settings (no API URL) and started an ephemeral server of its own: the flow's
    server never heard of the task runs, and the other server refused them (FOREIGN KEY) and outlived
    the flow."""
    script = tmp_path / "pool_flow.py"
    script.write_text(_PROCESS_POOL_FLOW)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[2])
    out = subprocess.run([sys.executable, str(script), str(tmp_path / "root")], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "TASK_RUNS ['COMPLETED', 'COMPLETED', 'COMPLETED']" in out.stdout, out.stdout + out.stderr[-3000:]
    assert "OTHER_SERVERS []" in out.stdout, out.stdout
    assert "GLOBAL_SETTINGS_RESTORED True" in out.stdout, out.stdout  # a caller's (a test harness's) comes back
    assert "FOREIGN KEY" not in out.stderr
