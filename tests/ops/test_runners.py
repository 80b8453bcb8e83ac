"""Task runners from the cluster config, exercised by real flows on a real (temporary) Prefect server."""

from __future__ import annotations

import os
import sys
import time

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
